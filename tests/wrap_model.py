"""The tiny wrap model of the path tests: one pin, a wrap cylinder whose quadrant makes a
path jump (built in the opensim interpreter, ``build``)."""

from __future__ import annotations

import subprocess

from ocp.opensim import opensim_python

# One pin q1 in [-0.4, 1.2] (ground -> b1). A cylinder of radius 2 cm about z at the pin,
# on ground, with the quadrant of argv[2]. m1 runs from ground (-0.1, 0.05) to b1 (0.1, 0)
# over the cylinder: with quadrant +x OpenSim sends it the long way round (325 degrees of
# arc) from q1 = pi/6 on, a jump of 135 mm; with "all" or +y it leaves the cylinder
# smoothly near q1 = -0.05. m2 (ground (0.1, 0.08) to b1 (0.08, -0.05)) wraps the same
# cylinder and is continuous with +x but jumps with +y, so the cylinder may not be
# changed in place for m1. With argv[3] == "via", m3 (ground to b1, no wrap) has a
# conditional via point active for q1 in [0.2, 1.2]: a jump no wrap-object change removes.
# argv[4] is q1's default value (the default pose).
BUILD = r"""
import sys
import opensim as osim
quadrant, via, default = sys.argv[2], sys.argv[3] == "via", float(sys.argv[4])
m = osim.Model()
m.setName("tiny_wrap")
b1 = osim.Body("b1", 1.0, osim.Vec3(0), osim.Inertia(0.01))
m.addBody(b1)
j = osim.PinJoint("j1", m.getGround(), osim.Vec3(0), osim.Vec3(0), b1, osim.Vec3(0), osim.Vec3(0))
c = j.updCoordinate()
c.setName("q1")
c.setRangeMin(-0.4)
c.setRangeMax(1.2)
c.setDefaultValue(default)
m.addJoint(j)
cyl = osim.WrapCylinder()
cyl.setName("cyl")
cyl.set_radius(0.02)
cyl.set_length(0.1)
cyl.set_quadrant(quadrant)
m.updGround().addWrapObject(cyl)
for name, o, i in (("m1", (-0.1, 0.05, 0), (0.1, 0, 0)), ("m2", (0.1, 0.08, 0), (0.08, -0.05, 0))):
    a = osim.PathActuator()
    a.setName(name)
    a.setOptimalForce(100.0)
    a.addNewPathPoint("o", m.getGround(), osim.Vec3(*o))
    a.addNewPathPoint("i", b1, osim.Vec3(*i))
    m.addForce(a)
    a.updGeometryPath().addPathWrap(cyl)
if via:
    a = osim.PathActuator()
    a.setName("m3")
    a.setOptimalForce(100.0)
    a.addNewPathPoint("o", m.getGround(), osim.Vec3(0, 0.1, 0))
    a.addNewPathPoint("m3_via", b1, osim.Vec3(0.05, 0.03, 0))
    a.addNewPathPoint("i", b1, osim.Vec3(0.1, 0, 0))
    m.addForce(a)
m.finalizeConnections()
m.printToXML(sys.argv[1])
if via:  # the via point becomes conditional (its Python constructor crashes OpenSim 4.6)
    text = open(sys.argv[1]).read()
    start = text.index('<PathPoint name="m3_via">')
    end = text.index("</PathPoint>", start) + len("</PathPoint>")
    point = text[start:end].replace("<PathPoint ", "<ConditionalPathPoint ")
    point = point.replace(
        "</PathPoint>",
        "<socket_coordinate>/jointset/j1/q1</socket_coordinate><range>0.2 1.2</range>"
        "</ConditionalPathPoint>",
    )
    open(sys.argv[1], "w").write(text[:start] + point + text[end:])
"""


def build(path, quadrant: str, via: bool = False, default: float = 0.0):
    args = [opensim_python(), "-c", BUILD, str(path), quadrant, "via" if via else "-"]
    subprocess.run([*args, str(default)], check=True, capture_output=True)
    return path
