"""A small MJCF probe model written by tests: two hinge DOFs and 2 or 3 tendon muscles
(``m_flex`` spans the elbow, ``m_ext`` elbow and wrist, the optional ``m_third`` the elbow,
so that it joins ``m_flex``'s spanned-DOF group)."""

from __future__ import annotations

from pathlib import Path

_MUSCLES = (
    ("m_flex", "s_a0", "s_b0"),
    ("m_ext", "s_a1", "s_c1"),
    ("m_third", "s_a0", "s_b2"),
)


def probe_mjcf(n_muscles: int = 2, third_site: float = 0.02) -> str:
    """The XML of a 2-DOF arm with ``n_muscles`` spatial-tendon muscles (2 or 3);
    ``third_site`` moves the distal site of the third muscle (an edit of its path)."""
    tendons = "\n".join(
        f'    <spatial name="t_{name}"><site site="{a}"/><site site="{b}"/></spatial>'
        for name, a, b in _MUSCLES[:n_muscles]
    )
    actuators = "\n".join(
        f'    <muscle name="{name}" tendon="t_{name}" force="100" lengthrange="0.05 0.5"/>'
        for name, _, _ in _MUSCLES[:n_muscles]
    )
    return f"""<mujoco model="probe">
  <compiler angle="radian"/>
  <worldbody>
    <body name="upper">
      <geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0" mass="1"/>
      <site name="s_a0" pos="0.05 0.03 0"/>
      <site name="s_a1" pos="0.05 -0.03 0"/>
      <body name="lower" pos="0.3 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-1.0 1.2"/>
        <geom type="capsule" size="0.02" fromto="0 0 0 0.25 0 0" mass="1"/>
        <site name="s_b0" pos="0.08 0.02 0"/>
        <site name="s_b2" pos="0.12 {third_site} 0"/>
        <body name="hand" pos="0.25 0 0">
          <joint name="wrist" type="hinge" axis="0 0 1" range="-0.8 0.8"/>
          <geom type="box" size="0.04 0.02 0.01" mass="0.3"/>
          <site name="s_c1" pos="0.05 -0.02 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
{tendons}
  </tendon>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


def write_probe(path: Path, n_muscles: int = 2, third_site: float = 0.02) -> Path:
    """Write ``probe_mjcf`` to ``path`` and return it."""
    path.write_text(probe_mjcf(n_muscles, third_site))
    return path
