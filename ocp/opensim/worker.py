"""The OpenSim side of ``ocp.opensim``: a script run in its own process, never imported.

OpenSim 4.6 bundles its own libcasadi, and ``import opensim`` beside ``import casadi`` fails
with undefined symbols in either order. So every OpenSim call runs here, in a process that
imports only the standard library, numpy and opensim; the toolkit starts it with
``python worker.py`` (a file, not ``-m``, so that no ``ocp/__init__.py`` is imported).

Protocol: one JSON request per line on stdin, ``{"command": NAME, "args": {...}}``; one
JSON reply per line, ``{"ok": true, "result": ...}`` or ``{"ok": false, "error": TEXT}``,
on the process's original stdout (OpenSim's own messages are sent to stderr). Arrays pass
through ``.npz`` files named in the arguments.

Conventions (docs/opensim.md): the model's DOFs are its independent coordinates
(unlocked, not prescribed, not the dependent coordinate of an enforced
``CoordinateCouplerConstraint``); every coupled coordinate is set from its coupler
function (``scale_factor * f(independents)``, exactly, in dependency order) before the
position stage is realised. Moment arms are returned as ``dL/dq`` (the toolkit's sign,
docs/spec.md section 0.3; OpenSim's ``computeMomentArm`` is ``-dL/dq``) by central
differences of the sampled length, with the coupled coordinates following.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import tempfile
import time
import traceback

import numpy as np

_PROTOCOL = os.fdopen(os.dup(1), "w", buffering=1)
os.dup2(2, 1)  # OpenSim's prints (C++ stdout and Python print) go to stderr

import opensim as osim  # noqa: E402

osim.Logger.setLevelString("error")

_MODELS: dict[str, object] = {}
_EVALUATORS: dict[str, _Evaluator] = {}


class ModelFileError(Exception):
    """OpenSim cannot load the user's model file (not XML, empty, not an OpenSim model);
    the reply says so (``"input": true``), so that the caller reports bad input."""


def _model(path: str):
    """The loaded model at ``path`` (connections finalised), kept for the process.

    Raises
    ------
    ModelFileError
        OpenSim cannot load or connect it; the reason whole, on one line (OpenSim's
        message spans several lines: the first ends at "SimTK Exception thrown at
        Xml.cpp:106:", the reason follows).
    """
    if path not in _MODELS:
        try:
            model = osim.Model(path)
            model.finalizeConnections()
        except Exception as err:  # OpenSim raises RuntimeError for every load failure
            raise ModelFileError(" ".join(str(err).split()) or type(err).__name__) from None
        _MODELS[path] = model
    return _MODELS[path]


def _scale_factor(coupler) -> float:
    return float(osim.PropertyHelper.getValueDouble(coupler.getPropertyByName("scale_factor")))


def _couplers(model) -> list[dict]:
    """Enforced coordinate couplers: dependent, independents, scale factor, function class."""
    out = []
    cset = model.getConstraintSet()
    for i in range(cset.getSize()):
        c = osim.CoordinateCouplerConstraint.safeDownCast(cset.get(i))
        if c is None or not c.get_isEnforced():
            continue
        names = c.getIndependentCoordinateNames()
        out.append(
            {
                "name": c.getName(),
                "dependent": c.getDependentCoordinateName(),
                "independent": [names.get(k) for k in range(names.getSize())],
                "scale_factor": _scale_factor(c),
                "function": c.getFunction().getConcreteClassName(),
            }
        )
    return out


def _path_actuators(model) -> list:
    """Every PathActuator (muscles included) of the force set, in order."""
    fs = model.getForceSet()
    out = []
    for i in range(fs.getSize()):
        pa = osim.PathActuator.safeDownCast(fs.get(i))
        if pa is not None:
            out.append(pa)
    return out


def _max_force(pa) -> float:
    muscle = osim.Muscle.safeDownCast(pa)
    return float(muscle.getMaxIsometricForce() if muscle is not None else pa.getOptimalForce())


def describe(model: str) -> dict:
    """Coordinates, couplers, muscles and the structural DOFs of every muscle."""
    m = _model(model)
    couplers = _couplers(m)
    dependent = {c["dependent"] for c in couplers}
    cs = m.getCoordinateSet()
    coords = []
    for i in range(cs.getSize()):
        c = cs.get(i)
        coords.append(
            {
                "name": c.getName(),
                "motion_type": int(c.getMotionType()),
                "range": [float(c.getRangeMin()), float(c.getRangeMax())],
                "default": float(c.getDefaultValue()),
                "locked": bool(c.getDefaultLocked()),
                "prescribed": bool(c.get_prescribed()),
                "dependent": c.getName() in dependent,
                "joint": c.getJoint().getName(),
            }
        )
    structural = _structural_dofs(m, couplers)
    muscles = [
        {
            "name": pa.getName(),
            "class": pa.getConcreteClassName(),
            "path": pa.getPath().getConcreteClassName(),
            "max_force": _max_force(pa),
            "structural_dofs": structural.get(pa.getName(), []),
        }
        for pa in _path_actuators(m)
    ]
    with open(model, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()
    return {
        "coordinates": coords,
        "couplers": couplers,
        "muscles": muscles,
        "sha256": digest,
        "opensim_version": osim.__version__,
    }


def _independents(names: set[str], couplers: list[dict]) -> set[str]:
    """Map coupled coordinates to the independent coordinates that drive them."""
    by_dep = {c["dependent"]: c["independent"] for c in couplers}
    out, todo, seen = set(), list(names), set()
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        if n in by_dep:
            todo.extend(by_dep[n])
        else:
            out.add(n)
    return out


def _structural_dofs(m, couplers: list[dict]) -> dict[str, list[str]]:
    """Per path actuator with a GeometryPath: the coordinates that can change its length.

    The bodies of its path points and wrap objects, the joints on the tree between them
    (up to their lowest common ancestor), the coordinates of moving and conditional path
    points, all mapped through the couplers to independent coordinates. A superset of
    the spanned DOFs; every other DOF has dL/dq = 0 exactly.
    """
    parent_joint = {}
    js = m.getJointSet()
    for i in range(js.getSize()):
        j = js.get(i)
        child = j.getChildFrame().findBaseFrame().getAbsolutePathString()
        parent = j.getParentFrame().findBaseFrame().getAbsolutePathString()
        coords = [j.get_coordinates(k).getName() for k in range(j.numCoordinates())]
        parent_joint[child] = (parent, coords)

    def chain(body: str) -> list[str]:
        out = [body]
        while out[-1] in parent_joint:
            out.append(parent_joint[out[-1]][0])
        return out

    result = {}
    for pa in _path_actuators(m):
        gp = osim.GeometryPath.safeDownCast(pa.getPath())
        if gp is None:
            fbp = osim.FunctionBasedPath.safeDownCast(pa.getPath())
            if fbp is not None:
                paths = fbp.getCoordinatePaths()
                names = {str(paths[k]).rsplit("/", 1)[-1] for k in range(len(paths))}
                result[pa.getName()] = sorted(_independents(names, couplers))
            continue
        bodies, extra = set(), set()
        pps = gp.getPathPointSet()
        for i in range(pps.getSize()):
            pp = pps.get(i)
            bodies.add(pp.getParentFrame().findBaseFrame().getAbsolutePathString())
            extra.update(describe_point_coordinates(pp))
        ws = gp.getWrapSet()
        for i in range(ws.getSize()):
            frame = ws.get(i).getWrapObject().getFrame()
            bodies.add(frame.findBaseFrame().getAbsolutePathString())
        chains = [chain(b) for b in bodies]
        common = set(chains[0]).intersection(*map(set, chains[1:])) if chains else set()
        coords = set(extra)
        for ch in chains:
            for body in ch:
                if body in common:
                    break
                coords.update(parent_joint[body][1])
        result[pa.getName()] = sorted(_independents(coords, couplers))
    return result


class _Evaluator:
    """Lengths of some path actuators on a reduced copy of a model.

    Only the named path actuators are kept; every joint whose coordinates are all held
    (and that no kept path point or coupler needs) is replaced by a weld at the held
    posture, so the position stage and the paths cost what the moving part needs.
    """

    def __init__(self, path: str, muscles: list[str], moving: list[str], held: dict) -> None:
        full = _model(path)
        couplers = _couplers(full)
        m = osim.Model(path)
        fs = m.updForceSet()
        keep = set(muscles)
        for i in reversed(range(fs.getSize())):
            if fs.get(i).getName() not in keep:
                fs.remove(i)
        cs = m.updCoordinateSet()
        for i in range(cs.getSize()):
            cs.get(i).set_clamped(False)
        m.finalizeConnections()
        state = m.initSystem()
        # coordinates that may move: the moving DOFs and whatever couplers drive from them
        needed = set(moving)
        for pa in _path_actuators(m):
            gp = osim.GeometryPath.safeDownCast(pa.getPath())
            if gp is not None:
                pps = gp.getPathPointSet()
                for i in range(pps.getSize()):
                    needed |= set(describe_point_coordinates(pps.get(i)))
        joint_coords = []
        for i in range(m.getJointSet().getSize()):
            j = m.getJointSet().get(i)
            joint_coords.append({j.get_coordinates(k).getName() for k in range(j.numCoordinates())})
        changed = True
        while changed:
            changed = False
            for coords in joint_coords:  # a kept joint keeps all its coordinates
                if coords & needed and not coords <= needed:
                    needed |= coords
                    changed = True
            for c in couplers:
                deps = {c["dependent"]}
                if (set(c["independent"]) & needed) and c["dependent"] not in needed:
                    needed |= deps
                    changed = True
                if c["dependent"] in needed and not set(c["independent"]) <= needed:
                    needed |= set(c["independent"])
                    changed = True
        self._set_posture(m, state, {**{n: 0.0 for n in moving}, **held}, couplers)
        m.realizePosition(state)
        js = m.updJointSet()
        welds = []
        for i in range(js.getSize()):
            j = js.get(i)
            coords = {j.get_coordinates(k).getName() for k in range(j.numCoordinates())}
            if not coords or coords & needed:
                continue
            pf, cf = j.getParentFrame(), j.getChildFrame()
            x_pc = cf.findTransformBetween(state, pf.findBaseFrame())
            x_c = cf.findTransformInBaseFrame()
            welds.append(
                (
                    j.getName(),
                    pf.findBaseFrame().getAbsolutePathString(),
                    cf.findBaseFrame().getAbsolutePathString(),
                    osim.Vec3(x_pc.p()),
                    osim.Vec3(x_pc.R().convertRotationToBodyFixedXYZ()),
                    osim.Vec3(x_c.p()),
                    osim.Vec3(x_c.R().convertRotationToBodyFixedXYZ()),
                )
            )
        removed = set()
        for name, *_ in welds:
            j = js.get(name)
            removed |= {j.get_coordinates(k).getName() for k in range(j.numCoordinates())}
        cset = m.updConstraintSet()
        for i in reversed(range(cset.getSize())):
            c = osim.CoordinateCouplerConstraint.safeDownCast(cset.get(i))
            if c is not None and c.getDependentCoordinateName() in removed:
                cset.remove(i)
        for name, parent, child, p, r, pc, rc in welds:
            js.remove(js.getIndex(name))
            parent_frame = osim.PhysicalFrame.safeDownCast(m.getComponent(parent))
            child_frame = osim.PhysicalFrame.safeDownCast(m.getComponent(child))
            m.addJoint(osim.WeldJoint(name, parent_frame, p, r, child_frame, pc, rc))
        m.finalizeConnections()
        fd, tmp = tempfile.mkstemp(suffix=".osim")
        os.close(fd)
        try:
            m.printToXML(tmp)
            self.model = osim.Model(tmp)
        finally:
            os.unlink(tmp)
        self.state = self.model.initSystem()
        self.couplers = [c for c in couplers if c["dependent"] not in removed]
        self._coupler_objects = []
        cset = self.model.getConstraintSet()
        for c in self.couplers:
            obj = osim.CoordinateCouplerConstraint.safeDownCast(cset.get(c["name"]))
            self._coupler_objects.append(
                (
                    self.model.getCoordinateSet().get(c["dependent"]),
                    [self.model.getCoordinateSet().get(n) for n in c["independent"]],
                    obj.getFunction(),
                    c["scale_factor"],
                )
            )
        self._coupler_objects = _ordered(self._coupler_objects)
        mcs = self.model.getCoordinateSet()
        for name, value in held.items():
            if name not in removed and mcs.contains(name):
                mcs.get(name).setValue(self.state, float(value), False)
        self.moving = [mcs.get(n) for n in moving]
        self.muscles = [
            osim.PathActuator.safeDownCast(self.model.getForceSet().get(n)) for n in muscles
        ]
        self.paths = [pa.getPath() for pa in self.muscles]
        self.n_coordinates = mcs.getSize()

    @staticmethod
    def _apply_couplers(m, state, couplers: list[dict]) -> None:
        cs, cset = m.getCoordinateSet(), m.getConstraintSet()
        objs = []
        for c in couplers:
            obj = osim.CoordinateCouplerConstraint.safeDownCast(cset.get(c["name"]))
            objs.append(
                (
                    cs.get(c["dependent"]),
                    [cs.get(n) for n in c["independent"]],
                    obj.getFunction(),
                    c["scale_factor"],
                )
            )
        _apply(_ordered(objs), state)

    @staticmethod
    def _set_posture(m, state, values: dict, couplers: list[dict]) -> None:
        cs = m.getCoordinateSet()
        for name, value in values.items():
            cs.get(name).setValue(state, float(value), False)
        _Evaluator._apply_couplers(m, state, couplers)

    def lengths(self, q: np.ndarray, which: list[int] | None = None) -> np.ndarray:
        """Lengths of the kept path actuators (``which``: a subset by index) at ``q``."""
        s = self.state
        for c, v in zip(self.moving, q, strict=True):
            c.setValue(s, float(v), False)
        _apply(self._coupler_objects, s)
        self.model.realizePosition(s)
        idx = range(len(self.paths)) if which is None else which
        return np.array([self.paths[k].getLength(s) for k in idx])


def describe_point_coordinates(pp) -> list[str]:
    """Coordinates a moving or conditional path point depends on."""
    out = []
    mpp = osim.MovingPathPoint.safeDownCast(pp)
    if mpp is not None:
        for has, get in (
            (mpp.hasXCoordinate, mpp.getXCoordinate),
            (mpp.hasYCoordinate, mpp.getYCoordinate),
            (mpp.hasZCoordinate, mpp.getZCoordinate),
        ):
            if has():
                out.append(get().getName())
    cpp = osim.ConditionalPathPoint.safeDownCast(pp)
    if cpp is not None and cpp.hasCoordinate():
        out.append(cpp.getCoordinate().getName())
    return out


def _coupler_objects(m, couplers: list[dict]) -> list:
    """(dependent coordinate, independent coordinates, function, scale factor) per
    coupler of ``m``, in dependency order (:func:`_ordered`)."""
    cs, cset = m.getCoordinateSet(), m.getConstraintSet()
    return _ordered(
        [
            (
                cs.get(c["dependent"]),
                [cs.get(x) for x in c["independent"]],
                osim.CoordinateCouplerConstraint.safeDownCast(cset.get(c["name"])).getFunction(),
                c["scale_factor"],
            )
            for c in couplers
        ]
    )


def _ordered(objs: list) -> list:
    """Couplers in dependency order (a coupler after those that set its independents)."""
    done, out, pending = set(), [], list(objs)
    dependents = {o[0].getName() for o in objs}
    while pending:
        rest = []
        for o in pending:
            if all(c.getName() not in dependents or c.getName() in done for c in o[1]):
                out.append(o)
                done.add(o[0].getName())
            else:
                rest.append(o)
        if len(rest) == len(pending):
            raise ValueError("couplers: circular coordinate couplers")
        pending = rest
    return out


def _apply(objs: list, state) -> None:
    for dep, indep, fn, scale in objs:
        x = osim.Vector(len(indep), 0.0)
        for k, c in enumerate(indep):
            x.set(k, c.getValue(state))
        dep.setValue(state, scale * fn.calcValue(x), False)


def _evaluator(path: str, muscles: list[str], moving: list[str], held: dict) -> _Evaluator:
    key = json.dumps([path, muscles, moving, sorted(held.items())])
    if key not in _EVALUATORS:
        if len(_EVALUATORS) > 8:
            _EVALUATORS.clear()
        _EVALUATORS[key] = _Evaluator(path, muscles, moving, held)
    return _EVALUATORS[key]


def sample(
    model: str,
    muscles: list[str],
    dofs: list[str],
    postures: str,
    output: str,
    moment_arm_dofs: list[str],
    structural: dict,
    step: float,
) -> dict:
    """Lengths (N, n_muscles) and dL/dq (N, n_muscles, n_dofs) at the postures of a file.

    ``postures`` is an .npz with ``q`` (N, n_dofs) in the order of ``dofs``; DOFs that are
    the same in every posture are held (welded in the reduced model). dL/dq comes from
    central differences q_j +- ``step`` for the DOFs in ``moment_arm_dofs`` that a muscle
    structurally depends on (``structural``), 0 for the other structural zeros and NaN for
    DOFs not in ``moment_arm_dofs``.
    """
    with np.load(postures) as data:
        q = np.array(data["q"], dtype=float)
    n, d = q.shape
    varying = [j for j in range(d) if np.ptp(q[:, j]) > 0]
    deriv = [j for j in range(d) if dofs[j] in set(moment_arm_dofs)]
    moving_idx = sorted(
        set(varying) | {j for j in deriv if any(dofs[j] in structural[m] for m in muscles)}
    )
    moving = [dofs[j] for j in moving_idx]
    held = {dofs[j]: float(q[0, j]) for j in range(d) if j not in moving_idx}
    ev = _evaluator(model, muscles, moving, held)
    lengths = np.empty((n, len(muscles)))
    moments = np.zeros((n, len(muscles), d))
    for j in range(d):
        if j not in deriv:
            moments[:, :, j] = np.nan
    who = {j: [k for k, m in enumerate(muscles) if dofs[j] in structural[m]] for j in deriv}
    t0 = time.perf_counter()
    for i in range(n):
        qi = q[i, moving_idx]
        lengths[i] = ev.lengths(qi)
        for pos, j in enumerate(moving_idx):
            if j not in who or not who[j]:
                continue
            up, down = qi.copy(), qi.copy()
            up[pos] += step
            down[pos] -= step
            lp = ev.lengths(up, who[j])
            lm = ev.lengths(down, who[j])
            moments[i, who[j], j] = (lp - lm) / (2.0 * step)
    seconds = time.perf_counter() - t0
    np.savez(output, lengths=lengths, moment_arms=moments)
    return {"seconds": seconds, "moving": moving, "coordinates_in_reduced_model": ev.n_coordinates}


def moment_arm_check(
    model: str, muscles: list[str], dofs: list[str], postures: str, output: str, step: float
) -> dict:
    """OpenSim's ``computeMomentArm`` against central differences, on the full model.

    Writes ``compute_moment_arm`` (N, n_muscles, n_dofs) as OpenSim returns it (-dL/dq
    by its convention) and ``central`` (dL/dq by central differences with the couplers
    applied); the caller compares ``-compute_moment_arm`` with ``central``.
    """
    with np.load(postures) as data:
        q = np.array(data["q"], dtype=float)
    m = osim.Model(model)
    cs = m.updCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).set_clamped(False)
    m.finalizeConnections()
    state = m.initSystem()
    couplers = _couplers(m)
    objs = _coupler_objects(m, couplers)
    coords = [cs.get(n) for n in dofs]
    pas = [osim.PathActuator.safeDownCast(m.getForceSet().get(n)) for n in muscles]

    def at(qi: np.ndarray) -> None:
        for c, v in zip(coords, qi, strict=True):
            c.setValue(state, float(v), False)
        _apply(objs, state)
        m.realizePosition(state)

    n, d = q.shape
    r = np.empty((n, len(muscles), d))
    central = np.empty_like(r)
    for i in range(n):
        for j in range(d):
            at(q[i])
            for k, pa in enumerate(pas):
                r[i, k, j] = pa.getPath().computeMomentArm(state, coords[j])
            up, down = q[i].copy(), q[i].copy()
            up[j] += step
            down[j] -= step
            at(up)
            lp = np.array([pa.getPath().getLength(state) for pa in pas])
            at(down)
            lm = np.array([pa.getPath().getLength(state) for pa in pas])
            central[i, :, j] = (lp - lm) / (2 * step)
    np.savez(output, compute_moment_arm=r, central=central)
    return {}


def lengths(model: str, muscles: list[str], dofs: list[str], postures: str, output: str) -> dict:
    """Lengths and OpenSim moment arms (``computeMomentArm``, -dL/dq) on the whole model,
    as loaded (no reduction): the round-trip check of an exported model."""
    with np.load(postures) as data:
        q = np.array(data["q"], dtype=float)
    m = osim.Model(model)
    cs = m.updCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).set_clamped(False)
    m.finalizeConnections()
    state = m.initSystem()
    couplers = _couplers(m)
    coords = [cs.get(n) for n in dofs]
    pas = [osim.PathActuator.safeDownCast(m.getForceSet().get(n)) for n in muscles]
    objs = _coupler_objects(m, couplers)
    out = np.empty((len(q), len(muscles)))
    r = np.empty((len(q), len(muscles), len(dofs)))
    for i, qi in enumerate(q):
        for c, v in zip(coords, qi, strict=True):
            c.setValue(state, float(v), False)
        _apply(objs, state)
        m.realizePosition(state)
        for k, pa in enumerate(pas):
            out[i, k] = pa.getLength(state)
            for j, c in enumerate(coords):
                r[i, k, j] = pa.getPath().computeMomentArm(state, c)
    np.savez(output, lengths=out, moment_arms=r)
    return {"path_classes": [pa.getPath().getConcreteClassName() for pa in pas]}


def term_order(dimension: int, order: int) -> list[list[int]]:
    """The exponent tuples of ``MultivariatePolynomialFunction``'s coefficients, in its
    order, read off ``getTermValues`` at the first primes (unique factorisation)."""
    f = osim.MultivariatePolynomialFunction()
    f.setDimension(dimension)
    f.setOrder(order)
    n = math.comb(dimension + order, order)
    f.setCoefficients(osim.Vector(n, 0.0))
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29][:dimension]
    values = f.getTermValues(osim.Vector([float(p) for p in primes]))
    out = []
    for i in range(values.size()):
        v = int(round(values.get(i)))
        exps = []
        for p in primes:
            e = 0
            while v % p == 0:
                v //= p
                e += 1
            exps.append(e)
        out.append(exps)
    return out


def _polynomial(terms: list, dimension: int, order: int, index: dict) -> object:
    """A ``MultivariatePolynomialFunction`` from [exponents, coefficient] pairs; ``index``
    maps an exponent tuple to its position in OpenSim's order (``term_order``)."""
    coefs = np.zeros(len(index))
    for exps, c in terms:
        coefs[index[tuple(exps)]] += c
    f = osim.MultivariatePolynomialFunction()
    f.setDimension(dimension)
    f.setOrder(order)
    f.setCoefficients(osim.Vector(coefs.tolist()))
    return f


def export(model: str, output: str, paths: list[dict]) -> dict:
    """Replace each named path actuator's path by a ``FunctionBasedPath``.

    ``paths``: per actuator ``muscle``, ``coordinates`` (names), ``order`` and
    ``length`` (a list of [exponents, coefficient] pairs in the coordinates themselves),
    optionally ``moment_arms`` (one such list per coordinate, OpenSim's -dL/dq sign).
    """
    m = osim.Model(model)
    m.finalizeConnections()
    cs = m.getCoordinateSet()
    for spec in paths:
        d, p = len(spec["coordinates"]), int(spec["order"])
        order = {tuple(e): i for i, e in enumerate(term_order(d, p))}

        fbp = osim.FunctionBasedPath()
        fbp.setName("path")
        for name in spec["coordinates"]:
            fbp.appendCoordinatePath(cs.get(name).getAbsolutePathString())
        fbp.setLengthFunction(_polynomial(spec["length"], d, p, order))
        for terms in spec.get("moment_arms") or []:
            fbp.appendMomentArmFunction(_polynomial(terms, d, p, order))
        pa = osim.PathActuator.safeDownCast(m.updForceSet().get(spec["muscle"]))
        pa.set_path(fbp)
    m.finalizeConnections()
    m.printToXML(output)
    return {"exported": [s["muscle"] for s in paths]}


def check_export(
    original: str, exported: str, muscles: list[str], dofs: list[str], postures: str, output: str
) -> dict:
    """The export's self-check: the lengths of ``muscles`` in the original and the exported
    model (whole models as loaded, coordinates unclamped), at the default pose and at the
    postures of a file (``q`` over ``dofs``), couplers applied as in ``lengths``.

    Writes ``original`` and ``exported`` (1 + N, n_muscles): row 0 with every coordinate
    of ``dofs`` at its default value, then the N postures.
    """
    with np.load(postures) as data:
        q = np.array(data["q"], dtype=float).reshape(-1, len(dofs))
    arrays, classes = {}, []
    for key, path in (("original", original), ("exported", exported)):
        m = osim.Model(path)
        cs = m.updCoordinateSet()
        for i in range(cs.getSize()):
            cs.get(i).set_clamped(False)
        m.finalizeConnections()
        state = m.initSystem()
        objs = _coupler_objects(m, _couplers(m))
        coords = [cs.get(n) for n in dofs]
        pas = [osim.PathActuator.safeDownCast(m.getForceSet().get(n)) for n in muscles]
        rows = np.vstack([[c.getDefaultValue() for c in coords], q])
        out = np.empty((len(rows), len(muscles)))
        for i, qi in enumerate(rows):
            for c, v in zip(coords, qi, strict=True):
                c.setValue(state, float(v), False)
            _apply(objs, state)
            m.realizePosition(state)
            for k, pa in enumerate(pas):
                out[i, k] = pa.getLength(state)
        arrays[key] = out
        classes = [pa.getPath().getConcreteClassName() for pa in pas]
    np.savez(output, **arrays)
    return {"path_classes": classes}


def time_kinematics(model: str, muscles: list[str], dofs: list[str], postures: str) -> dict:
    """Microseconds per posture on the whole model: lengths of all ``muscles``, and
    lengths plus ``computeMomentArm`` about every DOF each muscle spans structurally."""
    with np.load(postures) as data:
        q = np.array(data["q"], dtype=float)
    m = _model(model)
    couplers = _couplers(m)
    structural = _structural_dofs(m, couplers)
    state = m.initSystem()
    cs = m.getCoordinateSet()
    objs = _coupler_objects(m, couplers)
    coords = [cs.get(n) for n in dofs]
    pas = [osim.PathActuator.safeDownCast(m.getForceSet().get(n)) for n in muscles]
    pairs = [(pa, cs.get(n)) for pa in pas for n in structural[pa.getName()] if n in dofs]
    only, both = [], []
    clock = time.perf_counter_ns
    for qi in q:
        t0 = clock()
        for c, v in zip(coords, qi, strict=True):
            c.setValue(state, float(v), False)
        _apply(objs, state)
        m.realizePosition(state)
        [pa.getLength(state) for pa in pas]
        t1 = clock()
        [pa.getPath().computeMomentArm(state, c) for pa, c in pairs]
        t2 = clock()
        only.append((t1 - t0) / 1e3)
        both.append((t2 - t0) / 1e3)
    return {"lengths_us": only, "lengths_and_moment_arms_us": both, "pairs": len(pairs)}


def fit_opensim_paths(
    model: str,
    muscle: str,
    dofs: list[str],
    held: dict,
    postures: str,
    output: str,
    order: int,
) -> dict:
    """Run OpenSim's ``PolynomialPathFitter`` on one muscle of the reduced model.

    ``postures`` is an .npz with ``train`` (N, len(dofs)) and ``test`` (M, len(dofs)).
    The fitter trains on exactly the ``train`` postures: one Latin-hypercube sample per
    frame inside sampling bounds of +-1e-9 degrees (so each posture counts twice, which
    leaves least squares unchanged), order fixed to ``order`` (minimum = maximum), one
    thread. Its length function and its derivatives (dL/dq, our sign) are evaluated at
    ``test``; ``output`` gets ``lengths`` (M,) and ``moment_arms`` (M, len(dofs)).
    """
    import xml.etree.ElementTree as ET

    with np.load(postures) as data:
        train, test = np.array(data["train"], float), np.array(data["test"], float)
    ev = _Evaluator(model, [muscle], dofs, held)
    folder = tempfile.mkdtemp(prefix="ppf-")
    reduced_file = os.path.join(folder, "reduced.osim")
    ev.model.printToXML(reduced_file)
    m = osim.Model(reduced_file)
    dependents = {c["dependent"] for c in ev.couplers}
    # held coordinates that the reduced model keeps (they share a joint with a moving
    # one): tied to their held value by a constant coupler, so the fitter treats them as
    # coupled coordinates and leaves them out of the polynomial's arguments
    # (the constant coupler's independent coordinate is a pin of a massless-free dummy
    # body on ground, which no path spans: tying to a moving DOF makes OpenSim's
    # computeMomentArm about that DOF vanish)
    cs = m.getCoordinateSet()
    held_names = [
        cs.get(i).getName()
        for i in range(cs.getSize())
        if cs.get(i).getName() not in dofs
        and cs.get(i).getName() not in dependents
        and not cs.get(i).get_locked()
    ]
    if held_names:
        anchor = osim.Body("held_anchor", 1.0, osim.Vec3(0), osim.Inertia(1.0))
        m.addBody(anchor)
        pin = osim.PinJoint(
            "held_anchor_pin",
            m.getGround(),
            osim.Vec3(0),
            osim.Vec3(0),
            anchor,
            osim.Vec3(0),
            osim.Vec3(0),
        )
        pin.upd_coordinates(0).setName("held_anchor_q")
        m.addJoint(pin)
        m.finalizeConnections()
    cs = m.getCoordinateSet()
    for name in held_names:
        c = cs.get(name)
        tie = osim.CoordinateCouplerConstraint()
        tie.setName(f"held_{name}")
        names = osim.ArrayStr()
        names.append("held_anchor_q")
        tie.setIndependentCoordinateNames(names)
        tie.setDependentCoordinateName(name)
        tie.setFunction(osim.Constant(float(held.get(name, c.getDefaultValue()))))
        m.addConstraint(tie)
        dependents.add(name)
    m.finalizeConnections()
    m.initSystem()
    table = osim.TimeSeriesTable()
    labels, columns = [], []
    for i in range(cs.getSize()):
        c = cs.get(i)
        if c.getName() in dependents or c.get_locked():
            continue
        labels.append(c.getAbsolutePathString() + "/value")
        if c.getName() in dofs:
            columns.append(train[:, dofs.index(c.getName())])
        else:
            columns.append(np.full(len(train), float(held.get(c.getName(), c.getDefaultValue()))))
    table.setColumnLabels(labels)
    values = np.column_stack(columns)
    for k, row in enumerate(values):
        table.appendRow(0.01 * k, osim.RowVector(row.tolist()))
    table.addTableMetaDataString("inDegrees", "no")
    fitter = osim.PolynomialPathFitter()
    fitter.setModel(osim.ModelProcessor(m))
    fitter.setCoordinateValues(osim.TableProcessor(table))
    fitter.setOutputDirectory(folder)
    fitter.setMinimumPolynomialOrder(int(order))
    fitter.setMaximumPolynomialOrder(int(order))
    fitter.setNumSamplesPerFrame(1)
    fitter.setGlobalCoordinateSamplingBounds(osim.Vec2(-1e-9, 1e-9))
    fitter.setNumParallelThreads(1)
    t0 = time.perf_counter()
    fitter.run()
    seconds = time.perf_counter() - t0
    xml_files = [f for f in os.listdir(folder) if f.endswith("_FunctionBasedPathSet.xml")]
    root = ET.parse(os.path.join(folder, xml_files[0])).getroot()
    fbp = next(root.iter("FunctionBasedPath"))
    coordinate_paths = fbp.find("coordinate_paths").text.split()
    mpf = fbp.find("length_function").find("MultivariatePolynomialFunction")
    coefs = [float(x) for x in mpf.find("coefficients").text.split()]
    dimension, fit_order = int(mpf.find("dimension").text), int(mpf.find("order").text)
    f = osim.MultivariatePolynomialFunction()
    f.setDimension(dimension)
    f.setOrder(fit_order)
    f.setCoefficients(osim.Vector(coefs))
    names = [p.rstrip("/").split("/")[-1] for p in coordinate_paths]
    at = [dofs.index(n) if n in dofs else None for n in names]
    lengths = np.empty(len(test))
    moments = np.zeros((len(test), len(dofs)))
    vectors = []
    for i, q in enumerate(test):
        args = zip(at, names, strict=True)
        x = osim.Vector([float(q[j]) if j is not None else float(held[n]) for j, n in args])
        vectors.append(x)
        lengths[i] = f.calcValue(x)
        for k, j in enumerate(at):
            if j is not None:
                moments[i, j] = f.calcDerivative(osim.StdVectorInt([k]), x)
    t0 = time.perf_counter()
    for x in vectors:
        f.calcValue(x)
    evaluation_us = (time.perf_counter() - t0) / len(vectors) * 1e6
    np.savez(output, lengths=lengths, moment_arms=moments)
    return {
        "fit_seconds": seconds,
        "terms": len(coefs),
        "order": fit_order,
        "coordinates": names,
        "evaluation_us": evaluation_us,
        "coordinates_in_reduced_model": cs.getSize(),
    }


# --- muscle paths: wrap states, wrap-object edits, repaired models (ocp/opensim/paths.py) ---

#: the wrap-object properties ``path_states``/``write_repaired`` may change, by class
WRAP_PROPERTIES = {
    "WrapCylinder": ("radius", "length", "quadrant", "active"),
    "WrapSphere": ("radius", "quadrant", "active"),
    "WrapEllipsoid": ("dimensions", "quadrant", "active"),
    "WrapTorus": ("inner_radius", "outer_radius", "quadrant", "active"),
}
#: PathWrap methods by name (the ``method`` property)
WRAP_METHODS = {"axial": 0, "midpoint": 1, "hybrid": 2}

_EDITED: dict[str, _Evaluator] = {}


def _geometry_path(pa):
    return osim.GeometryPath.safeDownCast(pa.getPath())


def _typed(obj):
    """The wrap object as its concrete class (``WrapCylinder``, ...)."""
    return getattr(osim, obj.getConcreteClassName()).safeDownCast(obj)


def _wrap_object_properties(obj) -> dict:
    """A wrap object's class, frame, and the values of its editable properties."""
    kind = obj.getConcreteClassName()
    typed = _typed(obj)
    out = {"class": kind, "frame": obj.getFrame().getAbsolutePathString()}
    for name in WRAP_PROPERTIES.get(kind, ("quadrant", "active")):
        value = getattr(typed, f"get_{name}")()
        if name == "dimensions":
            out[name] = [float(value.get(k)) for k in range(3)]
        else:
            out[name] = _scalar_property(name, value)
    return out


def _scalar_property(name: str, value):
    """A wrap object's ``quadrant`` (text), ``active`` (bool) or size (float)."""
    if name == "quadrant":
        return str(value)
    if name == "active":
        return bool(value)
    return float(value)


def _default_posture(m, state, couplers: list[dict]) -> None:
    """Every coordinate at its default value, each coupled one set from its coupler."""
    cs = m.getCoordinateSet()
    for i in range(cs.getSize()):
        c = cs.get(i)
        c.setValue(state, float(c.getDefaultValue()), False)
    _apply(_coupler_objects(m, couplers), state)
    m.realizePosition(state)


def path_wraps(model: str, muscles: list[str]) -> dict:
    """Per muscle: its PathWraps (wrap object, method, range) in path order, the muscles
    sharing each wrap object, its conditional path points (coordinate and range), every
    wrap object's properties, and each muscle's length at the default pose (defaults,
    couplers applied) on the whole model."""
    m = _model(model)
    users: dict[str, list[str]] = {}
    for pa in _path_actuators(m):
        gp = _geometry_path(pa)
        if gp is None:
            continue
        ws = gp.getWrapSet()
        for i in range(ws.getSize()):
            users.setdefault(ws.get(i).getWrapObjectName(), []).append(pa.getName())
    out, objects = {}, {}
    fs = m.getForceSet()
    for name in muscles:
        pa = osim.PathActuator.safeDownCast(fs.get(name))
        gp = _geometry_path(pa)
        wraps = []
        if gp is not None:
            ws = gp.getWrapSet()
            for i in range(ws.getSize()):
                pw = ws.get(i)
                obj = pw.getWrapObject()
                objects[obj.getName()] = _wrap_object_properties(obj)
                wraps.append(
                    {
                        "path_wrap": pw.getName(),
                        "wrap_object": obj.getName(),
                        "method": pw.getMethodName(),
                        "range": [int(pw.get_range(0)), int(pw.get_range(1))],
                        "shared_with": [u for u in users[obj.getName()] if u != name],
                    }
                )
        conditional = []
        if gp is not None:
            pps = gp.getPathPointSet()
            for i in range(pps.getSize()):
                cpp = osim.ConditionalPathPoint.safeDownCast(pps.get(i))
                if cpp is not None:
                    conditional.append(
                        {
                            "name": cpp.getName(),
                            "coordinate": cpp.getCoordinate().getName(),
                            "range": [float(cpp.get_range(0)), float(cpp.get_range(1))],
                        }
                    )
        out[name] = {
            "path": pa.getPath().getConcreteClassName(),
            "path_points": 0 if gp is None else gp.getPathPointSet().getSize(),
            "wraps": wraps,
            "conditional_points": conditional,
        }
    copy = osim.Model(m)
    copy.finalizeConnections()
    state = copy.initSystem()
    _default_posture(copy, state, _couplers(copy))
    cfs = copy.getForceSet()
    default = {
        n: float(osim.PathActuator.safeDownCast(cfs.get(n)).getLength(state)) for n in muscles
    }
    return {"muscles": out, "wrap_objects": objects, "default_lengths": default}


def _set_property(obj, name: str, value) -> None:
    """Set one of ``WRAP_PROPERTIES`` of a wrap object (``dimensions``: three numbers)."""
    if name not in WRAP_PROPERTIES.get(obj.getConcreteClassName(), ("quadrant", "active")):
        raise ValueError(f"wrap object property {name!r} of {obj.getConcreteClassName()}")
    typed = _typed(obj)
    if name == "dimensions":
        value = osim.Vec3(*[float(v) for v in value])
    else:
        value = _scalar_property(name, value)
    getattr(typed, f"set_{name}")(value)


def _edit_path_wrap(pw, prop: str, value) -> None:
    if prop == "method":
        pw.setMethod(WRAP_METHODS[value])
    elif prop == "range":
        pw.set_range(0, int(value[0]))
        pw.set_range(1, int(value[1]))
    else:
        raise ValueError(f"path wrap property {prop!r}; allowed: method, range")


def _edit_path_point(gp, name: str, prop: str, value) -> None:
    cpp = osim.ConditionalPathPoint.safeDownCast(gp.updPathPointSet().get(name))
    if cpp is None or prop != "range":
        raise ValueError(
            f"path point {name!r} property {prop!r}; allowed: the range of a conditional path point"
        )
    cpp.set_range(0, float(value[0]))
    cpp.set_range(1, float(value[1]))


def _apply_edits(m, edits: list[dict], clone: bool) -> dict[str, str]:
    """Apply ``edits`` to model ``m`` (connected, not yet re-initialised).

    Each edit names a ``muscle``, one of its ``path_wrap``s, a ``target`` (``path_wrap``:
    the muscle's own PathWrap, ``method`` or ``range``; ``wrap_object``: the wrap object
    it uses, one of ``WRAP_PROPERTIES``; ``path_point``: the range of its conditional
    path point ``path_point``), a ``property`` and a ``value``. With ``clone``,
    a wrap object another path also uses is first copied, as ``<object>_<muscle>`` on the
    same frame, for this muscle alone (so every other path stays as it was). Returns the
    clones made: {muscle/path_wrap: clone name}.
    """
    clones: dict[str, str] = {}
    users: dict[str, set[str]] = {}
    for pa in _path_actuators(m):
        gp = _geometry_path(pa)
        if gp is not None:
            ws = gp.getWrapSet()
            for i in range(ws.getSize()):
                users.setdefault(ws.get(i).getWrapObjectName(), set()).add(pa.getName())
    fs = m.updForceSet()
    for e in edits:
        pa = osim.PathActuator.safeDownCast(fs.get(e["muscle"]))
        gp = osim.GeometryPath.safeDownCast(pa.updPath())
        if e["target"] == "path_point":
            _edit_path_point(gp, e.get("path_point", ""), e["property"], e["value"])
            continue
        pw = gp.updWrapSet().get(e["path_wrap"])
        if e["target"] == "path_wrap":
            _edit_path_wrap(pw, e["property"], e["value"])
            continue
        name = pw.getWrapObjectName()
        frame = osim.PhysicalFrame.safeDownCast(
            m.getComponent(pw.getWrapObject().getFrame().getAbsolutePathString())
        )
        key = f"{e['muscle']}/{e['path_wrap']}"
        if clone and users.get(name, set()) - {e["muscle"]} and key not in clones:
            copy = pw.getWrapObject().clone()
            new = f"{name}_{e['muscle']}"
            copy.setName(new)
            frame.addWrapObject(copy)
            pw.setWrapObject(copy)
            pw.set_wrap_object(new)
            users.setdefault(new, set()).add(e["muscle"])
            users[name].discard(e["muscle"])
            clones[key] = new
            name = new
        obj = None
        wset = frame.upd_WrapObjectSet()
        for i in range(wset.getSize()):
            if wset.get(i).getName() == name:
                obj = wset.get(i)
        _set_property(obj, e["property"], e["value"])
    return clones


def _edited_evaluator(base: _Evaluator, base_key: str, edits: list[dict]) -> _Evaluator:
    """A copy of ``base``'s reduced model (``_evaluator`` key ``base_key``) with ``edits``
    applied in place (the reduced model holds the muscle alone), its state at ``base``'s
    coordinate values."""
    key = json.dumps([base_key, edits])
    if key in _EDITED:
        return _EDITED[key]
    if len(_EDITED) > 3:
        _EDITED.clear()
    ev = _Evaluator.__new__(_Evaluator)
    m = osim.Model(base.model)
    m.finalizeConnections()
    _apply_edits(m, edits, clone=False)
    m.finalizeConnections()
    ev.model = m
    ev.state = m.initSystem()
    ev.couplers = base.couplers
    ev._coupler_objects = _coupler_objects(m, base.couplers)
    mcs, bcs = m.getCoordinateSet(), base.model.getCoordinateSet()
    for i in range(bcs.getSize()):
        mcs.get(bcs.get(i).getName()).setValue(ev.state, bcs.get(i).getValue(base.state), False)
    ev.moving = [mcs.get(c.getName()) for c in base.moving]
    ev.muscles = [
        osim.PathActuator.safeDownCast(m.getForceSet().get(p.getName())) for p in base.muscles
    ]
    ev.paths = [pa.getPath() for pa in ev.muscles]
    ev.n_coordinates = mcs.getSize()
    _EDITED[key] = ev
    return ev


def path_states(
    model: str,
    muscles: list[str],
    dofs: list[str],
    held: dict,
    postures: str,
    output: str,
    edits: list | None = None,
) -> dict:
    """Lengths and wrap states of ``muscles`` at the postures of a file, on the reduced
    model (``_Evaluator``: ``dofs`` move, ``held`` are welded or held), optionally with
    ``edits`` (``_apply_edits``) applied to it.

    ``output`` gets ``lengths`` (N, n_m); ``active`` (N, n_m, W): 1 where the muscle's
    w-th PathWrap is part of its current path (W: the most PathWraps of a muscle);
    ``arc`` (N, n_m, W): the path length on that wrap object; ``tangents`` (N, n_m, W, 6):
    the two wrap points in the wrap object's body frame (NaN where inactive);
    ``conditional`` (N, n_m, P): 1 where the muscle's p-th ``ConditionalPathPoint`` is
    part of its current path. The reply names the PathWraps and conditional path points
    of each muscle, in that order.
    """
    with np.load(postures) as data:
        q = np.array(data["q"], dtype=float)
    ev = _evaluator(model, muscles, dofs, held)
    if edits:
        ev = _edited_evaluator(ev, json.dumps([model, muscles, dofs, sorted(held.items())]), edits)
    gps = [osim.GeometryPath.safeDownCast(p) for p in ev.paths]
    names, conditional = [], []
    for gp in gps:
        ws = gp.getWrapSet() if gp is not None else None
        names.append([] if ws is None else [ws.get(i).getName() for i in range(ws.getSize())])
        points = []
        if gp is not None:
            pps = gp.getPathPointSet()
            for i in range(pps.getSize()):
                if osim.ConditionalPathPoint.safeDownCast(pps.get(i)) is not None:
                    points.append(pps.get(i).getName())
        conditional.append(points)
    w_max = max([len(n) for n in names] + [1])
    p_max = max([len(n) for n in conditional] + [1])
    n = len(q)
    lengths = np.empty((n, len(muscles)))
    active = np.zeros((n, len(muscles), w_max), dtype=np.int8)
    arc = np.zeros((n, len(muscles), w_max))
    tangents = np.full((n, len(muscles), w_max, 6), np.nan)
    on = np.zeros((n, len(muscles), p_max), dtype=np.int8)
    s = ev.state
    for i in range(n):
        lengths[i] = ev.lengths(q[i])
        for k, gp in enumerate(gps):
            if gp is None or not (names[k] or conditional[k]):
                continue
            current = gp.getCurrentPath(s)
            for p in range(current.getSize()):
                point = osim.PathWrapPoint.safeDownCast(current.get(p))
                if point is None:
                    name = current.get(p).getName()
                    if name in conditional[k]:
                        on[i, k, conditional[k].index(name)] = 1
                    continue
                wrap = point.getAbsolutePathString().rsplit("/", 2)[-2]
                w = names[k].index(wrap)
                active[i, k, w] = 1
                loc = point.getLocation(s)
                second = point.getName().endswith("2")
                tangents[i, k, w, 3 * second : 3 * second + 3] = [loc.get(j) for j in range(3)]
                arc[i, k, w] += point.getWrapLength(s)
    np.savez(output, lengths=lengths, active=active, arc=arc, tangents=tangents, conditional=on)
    return {"path_wraps": names, "conditional_points": conditional}


def write_repaired(model: str, output: str, edits: list[dict]) -> dict:
    """Write ``model`` with ``edits`` applied (``_apply_edits``, shared wrap objects cloned
    per muscle) to ``output``; the clones made."""
    m = osim.Model(model)
    m.finalizeConnections()
    clones = _apply_edits(m, edits, clone=True)
    m.finalizeConnections()
    m.initSystem()
    m.printToXML(output)
    return {"clones": clones}


COMMANDS = {
    "describe": describe,
    "sample": sample,
    "moment_arm_check": moment_arm_check,
    "lengths": lengths,
    "term_order": term_order,
    "export": export,
    "time_kinematics": time_kinematics,
    "fit_opensim_paths": fit_opensim_paths,
    "check_export": check_export,
    "path_wraps": path_wraps,
    "path_states": path_states,
    "write_repaired": write_repaired,
}


def main() -> None:
    """Serve requests from stdin until it closes."""
    for line in sys.stdin:
        if not line.strip():
            continue
        try:
            request = json.loads(line)
            result = COMMANDS[request["command"]](**request.get("args", {}))
            reply = {"ok": True, "result": result}
        except Exception as err:  # every failure goes back to the caller as text
            reply = {
                "ok": False,
                "error": f"{type(err).__name__}: {err}",
                "trace": traceback.format_exc(),
                "input": isinstance(err, ModelFileError),
            }
        _PROTOCOL.write(json.dumps(reply) + "\n")
        _PROTOCOL.flush()


if __name__ == "__main__":
    main()
