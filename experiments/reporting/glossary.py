"""The glossary at the end of every report: the terms that report uses, and only those.

:data:`GLOSSARY` declares each term once, with the pattern that finds it in a report's
text and its definition (equation numbers as in docs/spec.md). :func:`terms_used` finds the
terms of one report; :func:`glossary_markdown` writes the section.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["GLOSSARY", "Term", "glossary_markdown", "terms_used"]


@dataclass(frozen=True)
class Term:
    """A term of the reports.

    Attributes
    ----------
    term
        The term as the glossary prints it.
    pattern
        A regular expression that finds the term in a report's text.
    definition
        One or two sentences.
    """

    term: str
    pattern: str
    definition: str


GLOSSARY: tuple[Term, ...] = (
    Term(
        "seed",
        r"\bseed\b",
        "the dissertation whose models this toolkit restates (docs/spec.md); its published "
        "figures are the targets (`random seed` in the header is the seed of the run's "
        "random numbers).",
    ),
    Term("DOF", r"\bDOFs?\b", "degree of freedom: one joint angle of the model."),
    Term(
        "cDOF",
        r"\bcDOFs?\b",
        "controlled DOF: a joint whose torque the CMEs reproduce (on MyoHand the 8 of "
        "docs/spec.md 0.3: wrist pronation/supination and flexion, thumb CMC flexion and "
        "abduction, index to little MCP flexion); the other DOFs are held or left free.",
    ),
    Term(
        "CME",
        r"\bCMEs?\b",
        "computed muscle excitation: the excitation in [0, 1] of each muscle, found by "
        "optimisation so that the muscles produce the movement's joint torques (eq. 3-7 "
        "to 3-10).",
    ),
    Term(
        "EMG",
        r"\bEMG\b",
        "electromyography: the measured electrical activity of a muscle (here synthetic "
        "unless recordings are given).",
    ),
    Term(
        "ROM",
        r"\bROM\b",
        "range of motion of a DOF (upper minus lower joint limit); deviations are given in "
        "% of it.",
    ),
    Term(
        "K*",
        r"K\*",
        "the reference joint stiffness of each cDOF (eq. 3-10, docs/spec.md 2.5; 0.707 "
        "N m/rad at the wrist). A stiffness level `1` means the QP asks for 1 x K*, `0` "
        "for zero stiffness.",
    ),
    Term(
        '"any"',
        r"\"any\"|stiffness any|\|\s*any\s*\|",
        "the stiffness level without stiffness rows: the QP leaves the joint stiffness "
        "free (it may come out negative).",
    ),
    Term(
        "measured stiffness",
        r"measured stiffness|k_measured|measured K\b",
        "-dtau/dq of the net muscle torque at the solution (active plus passive, "
        "eq. 3-9). A negative value means the muscles push the joint further "
        "away when it is displaced: no stiffness row asks for more at that level.",
    ),
    Term(
        "coactivation",
        r"coactivation",
        "the share of agonist-antagonist co-contraction at a cDOF (eq. 3-11), from the "
        "excitations and the moment arms.",
    ),
    Term(
        "FV",
        r"\bFV\b",
        "the force-velocity relation of the Hill muscle model (eq. 3-4): a shortening "
        "muscle produces less force.",
    ),
    Term(
        "ECC",
        r"\bECC\b",
        "excitation-contraction coupling: the first-order activation dynamics from "
        "excitation to activation (eq. 3-1; its inverse eq. 3-8).",
    ),
    Term("adot", r"\badot\b", "da/dt, the rate of change of the activation."),
    Term("Fpass", r"\bFpass\b", "the passive force of a stretched muscle (eq. 3-2, 3-5)."),
    Term(
        "QP",
        r"\bQPs?\b",
        "quadratic program: the per-posture or per-frame optimisation of the static CMEs "
        "(eq. 3-7, 3-10).",
    ),
    Term(
        "sequential method",
        r"\bsequential\b",
        "the seed's method for movements: one QP per frame with finite-difference "
        "activation rates and the inverse ECC, no feedback.",
    ),
    Term(
        "OCP",
        r"\bOCPs?\b",
        "optimal control problem: the trajectory optimisation of a whole movement through "
        "the ECC ODE (docs/dynamic_cmes.md).",
    ),
    Term(
        "NLP",
        r"\bNLP\b",
        "nonlinear program, solved here by IPOPT or, for the reachable OCP, by the "
        "structure-exploiting interior point (ipm).",
    ),
    Term(
        "frame",
        r"\bframes?\b",
        "one time sample of a movement (100 Hz by default); the sequential method solves "
        "one QP per frame, and `151 frames optimal` counts them.",
    ),
    Term(
        "max static torque",
        r"max(?:imum)? static torque",
        "the largest torque the muscles can produce at a DOF in the posture, at full "
        "activation (the normalisation of the torque error).",
    ),
    Term(
        "clipped",
        r"\bclipp(?:ed|ing)\b",
        "excitations the inverse ECC puts outside [0, 1] and that are cut back to it.",
    ),
    Term("p99", r"\bp(?:99|95|90)\b", "p99, p95, p90: the 99th, 95th, 90th percentile."),
    Term(
        "CMC, MCP, PIP, DIP, IP",
        r"\b(?:CMC|MCP\d?|PIP|DIP|IP)\b",
        "finger and thumb joints: carpometacarpal, metacarpophalangeal, proximal and "
        "distal interphalangeal, interphalangeal (thumb).",
    ),
    Term("r", r"\br = |\bmean r\b|\br per\b|\br of\b", "Pearson's correlation coefficient."),
    Term(
        "R^2",
        r"\b[Rr]\^2",
        "coefficient of determination (1 - residual / total sum of squares); r^2 of a "
        "straight-line fit.",
    ),
    Term("RMSE", r"\bRMSE\b", "root mean square error."),
    Term(
        "UP, CP",
        r"\b(?:UP|CP)\b",
        "unconstrained and constrained polynomials (seed chapter 2): the CP moment arms are "
        "the derivatives of the length polynomial (eq. 2-2).",
    ),
    Term("AICc", r"\bAICc\b", "corrected Akaike information criterion (eq. 2-3, 2-4)."),
    Term(
        "SI",
        r"\bSI\b",
        "similarity index of two polynomials' term sets, % of shared terms (eq. 2-5).",
    ),
    Term("PCA, PC", r"\bPCA\b|\bPCs?\b", "principal component analysis, principal component."),
    Term(
        "Jc",
        r"\bJc\b",
        "the CPG fit cost of eq. 4-4: H (phases against Halbertsma), M (speed range), "
        "O (bilateral flexor coactivation), C (left/right asymmetry).",
    ),
    Term("Tc", r"\bTc\b", "the cycle duration of a step (s)."),
    Term(
        "Halbertsma, Goslow",
        r"Halbertsma|Goslow",
        "the cat walking data the CPG is fitted to: phase durations against cycle "
        "duration (Halbertsma) and speed against cycle duration (Goslow).",
    ),
    Term(
        "Poincare multiplier",
        r"Poincar[eé] multiplier|\bmultiplier\b",
        "the eigenvalue of the return map of the walking orbit: below 1 the orbit attracts "
        "transients, above 1 it repels them.",
    ),
    Term(
        "RK4, Maclaurin",
        r"\bRK4\b|Maclaurin",
        "the fourth-order Runge-Kutta step and the truncated Maclaurin series of the "
        "matrix exponential, against the closed form between events (eq. 4-8 to 4-10).",
    ),
    Term("alpha", r"\balpha\b", "the speed ratio V_left / V_right of an asymmetric CPG."),
    Term("u", r"\binputs? u\b|\bu = ", "the descending input to the CPG; V = u is the target."),
)


def terms_used(text: str, terms: Sequence[Term] = ()) -> list[Term]:
    """The glossary terms ``text`` uses, in glossary order, then the kind's own ``terms``.

    Parameters
    ----------
    text
        A report's Markdown.
    terms
        Terms of one experiment kind (its ``GLOSSARY``), after the shared ones.

    Returns
    -------
    list of Term
        Each term whose pattern occurs in ``text``.
    """
    return [t for t in (*GLOSSARY, *terms) if re.search(t.pattern, text)]


def glossary_markdown(text: str, terms: Sequence[Term] = ()) -> str:
    """The ``## Glossary`` section for the report ``text`` (empty when it uses no term).

    Parameters
    ----------
    text
        The report's Markdown without its glossary.
    terms
        The experiment kind's own terms (``GLOSSARY`` of its ``run`` module), so that a
        new kind adds its words without editing this shared list.

    Returns
    -------
    str
        A heading and one bullet per term used, or ``""``.
    """
    used = terms_used(text, terms)
    if not used:
        return ""
    lines = ["## Glossary", ""] + [f"- `{t.term}`: {t.definition}" for t in used]
    return "\n".join(lines) + "\n"
