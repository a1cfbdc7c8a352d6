#!/usr/bin/env python3
"""Small OpenSim models, one per element kind sinew imports, and OpenSim 4.6's numbers on them.

    python3 tools/crosscheck/opensim_elements.py [--out tests/data/opensim/elements]

Writes one `.osim` per kind (UniversalJoint, GimbalJoint, BallJoint, PlanarJoint, FreeJoint,
MultiplierFunction, PolynomialFunction, NaturalCubicSpline, PiecewiseLinearFunction, locked
and prescribed coordinates, a nonlinear CoordinateCouplerConstraint, CoordinateLimitForce,
CoordinateActuator / PointActuator / TorqueActuator) and `reference.json`: for each model, at
random states within the coordinate ranges, what OpenSim 4.6 computes (`pip install opensim`):

  q, qd        the state in sinew's independent coordinates (rad or m; rad/s or m/s)
  M, c, g      SimbodyMatterSubsystem.calcM and InverseDynamicsSolver (forces off), reduced to
               sinew's coordinates (J^T M J with J = du/dqdot: couplers and, for Ball and Free
               joints, N^-1), as tools/crosscheck/opensim_model.py does
  c_from_M     the Coriolis term of OpenSim's M (its Christoffel symbols by central differences,
               h = 1e-5): where OpenSim's inverse dynamics disagrees with it (three rotations
               driven by one coordinate, the three_rotations model), sinew is checked against this
  lengths      Muscle.getLength, one per muscle (m)
  arms         Muscle.computeMomentArm per independent coordinate (m), through N^-1 where needed
  limit_forces CoordinateLimitForce.calcLimitForce (N m or N), per force
  actuators    each actuator's generalized force per unit actuation in sinew's coordinates:
               InverseDynamicsSolver with the actuator alone applied, its actuation overridden
               to 1, minus the same without it (J^T of the difference)

The Rust tests (tests/suite/osim_elements.rs) import each model and compare. The models are
written here (no OpenSim model file is copied); the numbers are OpenSim's.
"""

import argparse
import json
import os
import sys

import numpy as np
import opensim as osim

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)
from opensim_model import OsimModel, coriolis_from_mass_matrix  # noqa: E402


def v3(v):
    return " ".join(repr(float(x)) for x in v)


def body(name, mass=1.0, com=(0.01, -0.2, 0.02), inertia=(0.05, 0.01, 0.04, 0.001, -0.002, 0.003)):
    return f"""<Body name="{name}"><mass>{mass}</mass><mass_center>{v3(com)}</mass_center>
<inertia>{v3(inertia)}</inertia></Body>"""


def frame(name, parent, t=(0, 0, 0), o=(0, 0, 0)):
    return f"""<PhysicalOffsetFrame name="{name}"><socket_parent>{parent}</socket_parent>
<translation>{v3(t)}</translation><orientation>{v3(o)}</orientation></PhysicalOffsetFrame>"""


def coord(name, default=0.0, rng=(-1.2, 1.2), locked=False, prescribed=None):
    pf = f"<prescribed_function>{prescribed}</prescribed_function><prescribed>true</prescribed>" if prescribed else ""
    return f"""<Coordinate name="{name}"><default_value>{default}</default_value><range>{v3(rng)}</range>
<locked>{'true' if locked else 'false'}</locked>{pf}</Coordinate>"""


def joint(cls, name, parent, child, coords=(), pt=(0, 0, 0), po=(0, 0, 0), ct=(0, 0, 0), co=(0, 0, 0), extra=""):
    pname, cname = f"{parent.strip('/').split('/')[-1]}_offset_{name}", f"{child.strip('/').split('/')[-1]}_offset_{name}"
    return f"""<{cls} name="{name}"><socket_parent_frame>{pname}</socket_parent_frame>
<socket_child_frame>{cname}</socket_child_frame><coordinates>{''.join(coords)}</coordinates>
<frames>{frame(pname, parent, pt, po)}{frame(cname, child, ct, co)}</frames>{extra}</{cls}>"""


def axis(name, coords, ax, fn):
    return f"""<TransformAxis name="{name}"><coordinates>{coords}</coordinates><axis>{v3(ax)}</axis>{fn}</TransformAxis>"""


def transform(axes):
    """A SpatialTransform from {axis name: (coords, axis, function xml)}; the other axes are
    zero, along unit axes not collinear with the given ones (OpenSim refuses collinear axes)."""
    out = []
    for kind in ["rotation", "translation"]:
        given = [axes[f"{kind}{k}"][1] for k in (1, 2, 3) if f"{kind}{k}" in axes]
        free = [u for u in [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
                if all(np.linalg.norm(np.cross(u, g)) > 1e-3 for g in given)]
        for k in (1, 2, 3):
            n = f"{kind}{k}"
            if n in axes:
                c, a, f = axes[n]
                out.append(axis(n, c, a, f))
            else:
                out.append(axis(n, "", free.pop(0), "<Constant><value>0</value></Constant>"))
    return f"<SpatialTransform>{''.join(out)}</SpatialTransform>"


def linear(m=1.0, b=0.0):
    return f"<LinearFunction><coefficients>{m} {b}</coefficients></LinearFunction>"


def spline(kind, x, y):
    return f"<{kind}><x>{v3(x)}</x><y>{v3(y)}</y></{kind}>"


def muscle(name, points, moving=""):
    pts = "".join(
        f"""<PathPoint name="{name}-P{k}"><socket_parent_frame>/bodyset/{b}</socket_parent_frame>
<location>{v3(p)}</location></PathPoint>""" if b != "ground" else
        f"""<PathPoint name="{name}-P{k}"><socket_parent_frame>/ground</socket_parent_frame>
<location>{v3(p)}</location></PathPoint>""" for k, (b, p) in enumerate(points))
    return f"""<Thelen2003Muscle name="{name}"><GeometryPath name="path"><PathPointSet><objects>{pts}{moving}</objects>
</PathPointSet></GeometryPath><max_isometric_force>500</max_isometric_force><optimal_fiber_length>0.1</optimal_fiber_length>
<tendon_slack_length>0.2</tendon_slack_length></Thelen2003Muscle>"""


def model(name, bodies, joints, forces="", constraints=""):
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<!-- A test model of sinew (tools/crosscheck/opensim_elements.py). -->
<OpenSimDocument Version="40000">
<Model name="{name}"><gravity>0 -9.80665 0</gravity>
<credits>sinew test model ({name}), written by tools/crosscheck/opensim_elements.py</credits>
<BodySet name="bodyset"><objects>{''.join(bodies)}</objects></BodySet>
<JointSet name="jointset"><objects>{''.join(joints)}</objects></JointSet>
<ConstraintSet name="constraintset"><objects>{constraints}</objects></ConstraintSet>
<ForceSet name="forceset"><objects>{forces}</objects></ForceSet>
</Model>
</OpenSimDocument>
"""


# ---------------------------------------------------------------------------------------------
# One model per element kind.

def m_universal():
    j = [joint("UniversalJoint", "u", "/ground", "/bodyset/a", [coord("u_x"), coord("u_y", 0.2)],
               pt=(0.1, 0.9, -0.05), po=(0.3, -0.2, 0.5), ct=(0.0, 0.25, 0.01), co=(-0.1, 0.2, 0.0)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.45, 0), po=(0.1, 0, 0))]
    f = muscle("m1", [("ground", (0.05, 1.1, 0.02)), ("a", (0.03, -0.2, 0.01)), ("b", (0.02, -0.1, 0.0))]) + \
        muscle("m2", [("a", (-0.03, -0.1, 0.02)), ("b", (-0.02, -0.15, 0.01))])
    return model("universal_joint", [body("a"), body("b", 0.7)], j, f)


def m_gimbal():
    j = [joint("GimbalJoint", "g", "/ground", "/bodyset/a", [coord("g_x"), coord("g_y", 0.1), coord("g_z", -0.2)],
               pt=(0.0, 1.0, 0.0), po=(0.1, 0.2, -0.3), ct=(0.0, 0.2, 0.0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.05)), ("a", (0.04, -0.3, 0.02))]) + \
        muscle("m2", [("ground", (-0.1, 0.9, -0.05)), ("a", (-0.03, -0.1, 0.05))])
    return model("gimbal_joint", [body("a")], j, f)


def m_ball():
    j = [joint("BallJoint", "ball", "/ground", "/bodyset/a", [coord("b_x", 0.1), coord("b_y", -0.1), coord("b_z", 0.2)],
               pt=(0.0, 1.0, 0.1), po=(0.2, 0.0, 0.1), ct=(0.0, 0.25, 0.0), co=(0.0, 0.1, 0.0)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.45, 0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.05)), ("a", (0.04, -0.3, 0.02)), ("b", (0.0, -0.1, 0.01))]) + \
        muscle("m2", [("ground", (-0.1, 0.9, -0.05)), ("a", (-0.03, -0.1, 0.05))])
    return model("ball_joint", [body("a"), body("b", 0.5)], j, f)


def m_planar():
    j = [joint("PlanarJoint", "plane", "/ground", "/bodyset/a", [coord("p_rz"), coord("p_tx", 0.1), coord("p_ty", 0.9)],
               po=(0.0, 0.3, 0.0), ct=(0.0, 0.1, 0.0)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.4, 0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0)), ("b", (0.0, -0.1, 0.0))]) + \
        muscle("m2", [("a", (-0.03, -0.1, 0.0)), ("b", (-0.02, -0.2, 0.0))])
    return model("planar_joint", [body("a"), body("b", 0.5)], j, f)


def m_free():
    cs = [coord("f_rx", 0.1), coord("f_ry", 0.2), coord("f_rz", -0.1),
          coord("f_tx", 0.1, (-1, 1)), coord("f_ty", 1.0, (0, 2)), coord("f_tz", -0.1, (-1, 1))]
    j = [joint("FreeJoint", "free", "/ground", "/bodyset/a", cs, po=(0.0, 0.2, 0.1), ct=(0.0, 0.1, 0.02)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.4, 0))]
    f = muscle("m1", [("a", (0.04, -0.3, 0.0)), ("b", (0.0, -0.1, 0.0))]) + \
        muscle("m2", [("ground", (0.1, 1.5, 0.0)), ("a", (-0.03, -0.1, 0.0))])
    return model("free_joint", [body("a"), body("b", 0.5)], j, f)


def custom(name, axes, coords, **kw):
    return joint("CustomJoint", name, kw.pop("parent", "/ground"), kw.pop("child", "/bodyset/a"), coords,
                 extra=transform(axes), **kw)


def m_multiplier():
    inner = spline("SimmSpline", [-1.5, -0.5, 0.2, 0.9, 1.5], [0.01, -0.02, 0.03, 0.0, -0.01])
    chain = f"<MultiplierFunction><function><MultiplierFunction><function>{inner}</function><scale>1.3</scale></MultiplierFunction></function><scale>0.8</scale></MultiplierFunction>"
    single = f"<MultiplierFunction><function>{inner}</function><scale>1.7</scale></MultiplierFunction>"
    axes = {"rotation1": ("k", (0, 0, 1), linear()), "translation1": ("k", (1, 0, 0), chain),
            "translation2": ("k", (0, 1, 0), single)}
    j = [custom("knee", axes, [coord("k", 0.3)], pt=(0, 1.0, 0), ct=(0, 0.2, 0)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.4, 0))]
    moving = f"""<MovingPathPoint name="mv"><socket_parent_frame>/bodyset/a</socket_parent_frame>
<x_location>{single}</x_location><y_location>{linear(0.05, -0.1)}</y_location><z_location><Constant><value>0.01</value></Constant></z_location>
<socket_x_coordinate>/jointset/knee/k</socket_x_coordinate><socket_y_coordinate>/jointset/knee/k</socket_y_coordinate>
<socket_z_coordinate>/jointset/knee/k</socket_z_coordinate></MovingPathPoint>"""
    # The moving point follows a point on another body: OpenSim's force model (and so its
    # computeMomentArm) leaves out a moving point's own motion along a segment whose ends are
    # on one body (GeometryPath::addInEquivalentForces), where sinew's arms are -dL/dq.
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0))], moving) + \
        muscle("m2", [("a", (-0.03, -0.1, 0.0)), ("b", (-0.02, -0.2, 0.0))])
    return model("multiplier_function", [body("a"), body("b", 0.5)], j, f)


def m_polynomial():
    poly = "<PolynomialFunction><coefficients>0.3 -0.2 0.9 0.05</coefficients></PolynomialFunction>"
    axes = {"rotation1": ("k", (0, 0, 1), poly),
            "translation1": ("k", (1, 0, 0), "<PolynomialFunction><coefficients>0.02 -0.01 0.03</coefficients></PolynomialFunction>")}
    j = [custom("knee", axes, [coord("k", 0.3)], pt=(0, 1.0, 0), ct=(0, 0.2, 0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0))]) + \
        muscle("m2", [("ground", (-0.1, 0.8, 0.02)), ("a", (-0.03, -0.1, 0.0))])
    return model("polynomial_function", [body("a")], j, f)


def m_natural():
    x, y = [-1.5, -0.6, 0.0, 0.7, 1.5], [0.0, 0.02, -0.01, 0.015, 0.03]
    axes = {"rotation1": ("k", (0, 0, 1), linear()),
            "translation1": ("k", (1, 0, 0), spline("NaturalCubicSpline", x, y)),
            "translation2": ("k", (0, 1, 0), spline("NaturalCubicSpline", x, [v * -0.5 for v in y]))}
    j = [custom("knee", axes, [coord("k", 0.3)], pt=(0, 1.0, 0), ct=(0, 0.2, 0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0))]) + \
        muscle("m2", [("ground", (-0.1, 0.8, 0.02)), ("a", (-0.03, -0.1, 0.0))])
    return model("natural_cubic_spline", [body("a")], j, f)


def m_piecewise():
    x, y = [-1.0, -0.3, 0.4, 1.1], [0.0, 0.03, -0.02, 0.01]
    axes = {"rotation1": ("k", (0, 0, 1), linear()),
            "translation1": ("k", (1, 0, 0), spline("PiecewiseLinearFunction", x, y))}
    j = [custom("knee", axes, [coord("k", 0.3, (-1.4, 1.4))], pt=(0, 1.0, 0), ct=(0, 0.2, 0))]
    moving = f"""<MovingPathPoint name="mv"><socket_parent_frame>/bodyset/a</socket_parent_frame>
<x_location>{spline("PiecewiseLinearFunction", x, [0.05 + v for v in y])}</x_location><y_location><Constant><value>-0.2</value></Constant></y_location>
<z_location><Constant><value>0.0</value></Constant></z_location>
<socket_x_coordinate>/jointset/knee/k</socket_x_coordinate><socket_y_coordinate>/jointset/knee/k</socket_y_coordinate>
<socket_z_coordinate>/jointset/knee/k</socket_z_coordinate></MovingPathPoint>"""
    # The moving point follows a point on another body: OpenSim's force model (and so its
    # computeMomentArm) leaves out a moving point's own motion along a segment whose ends are
    # on one body (GeometryPath::addInEquivalentForces), where sinew's arms are -dL/dq.
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0))], moving) + \
        muscle("m2", [("ground", (-0.1, 0.8, 0.02)), ("a", (-0.03, -0.1, 0.0))])
    return model("piecewise_linear_function", [body("a")], j, f)


def m_locked():
    j = [joint("PinJoint", "hip", "/ground", "/bodyset/a", [coord("hip", 0.2)], pt=(0, 1.0, 0)),
         joint("PinJoint", "knee", "/bodyset/a", "/bodyset/b", [coord("knee", 0.4, locked=True)], pt=(0, -0.4, 0)),
         joint("SliderJoint", "slide", "/bodyset/b", "/bodyset/c",
               [coord("slide", 0.0, (-0.5, 0.5), prescribed="<Constant><value>0.07</value></Constant>")],
               pt=(0, -0.3, 0), po=(0, 0, 0.4)),
         joint("PinJoint", "ankle", "/bodyset/c", "/bodyset/d", [coord("ankle", -0.1)], pt=(0, -0.2, 0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0)), ("b", (0.02, -0.1, 0.0))]) + \
        muscle("m2", [("a", (-0.03, -0.1, 0.0)), ("d", (-0.02, -0.1, 0.0))])
    return model("locked_prescribed", [body("a"), body("b", 0.6), body("c", 0.4), body("d", 0.3)], j, f)


def m_coupler():
    axes = {"rotation1": ("k", (0, 0, 1), linear()),
            "translation1": ("p", (1, 0, 0), linear(0.03)),
            "translation2": ("p", (0, 1, 0), "<PolynomialFunction><coefficients>0.01 -0.02 0.0</coefficients></PolynomialFunction>")}
    j = [custom("knee", axes, [coord("k", 0.3), coord("p", 0.0, (-3, 3))], pt=(0, 1.0, 0), ct=(0, 0.2, 0)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.4, 0))]
    fn = spline("SimmSpline", [-1.5, -0.5, 0.3, 1.0, 1.6], [-0.9, -0.2, 0.4, 0.5, 0.8])
    c = f"""<CoordinateCouplerConstraint name="couple"><isEnforced>true</isEnforced>
<coupled_coordinates_function>{fn}</coupled_coordinates_function>
<independent_coordinate_names>k</independent_coordinate_names><dependent_coordinate_name>p</dependent_coordinate_name>
<scale_factor>1.4</scale_factor></CoordinateCouplerConstraint>"""
    moving = f"""<MovingPathPoint name="mv"><socket_parent_frame>/bodyset/a</socket_parent_frame>
<x_location>{linear(0.02, 0.04)}</x_location><y_location><Constant><value>-0.2</value></Constant></y_location>
<z_location><Constant><value>0.0</value></Constant></z_location>
<socket_x_coordinate>/jointset/knee/p</socket_x_coordinate><socket_y_coordinate>/jointset/knee/p</socket_y_coordinate>
<socket_z_coordinate>/jointset/knee/p</socket_z_coordinate></MovingPathPoint>"""
    # The moving point follows a point on another body: OpenSim's force model (and so its
    # computeMomentArm) leaves out a moving point's own motion along a segment whose ends are
    # on one body (GeometryPath::addInEquivalentForces), where sinew's arms are -dL/dq.
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0))], moving) + \
        muscle("m2", [("a", (-0.03, -0.1, 0.0)), ("b", (-0.02, -0.2, 0.0))])
    return model("coordinate_coupler", [body("a"), body("b", 0.5)], j, f, c)


def m_limit():
    j = [joint("PinJoint", "hip", "/ground", "/bodyset/a", [coord("hip", 0.2, (-2, 2))], pt=(0, 1.0, 0)),
         joint("SliderJoint", "slide", "/bodyset/a", "/bodyset/b", [coord("slide", 0.0, (-0.5, 0.5))], pt=(0, -0.4, 0))]
    clf = """<CoordinateLimitForce name="{n}"><coordinate>{c}</coordinate><upper_stiffness>{ku}</upper_stiffness>
<upper_limit>{qu}</upper_limit><lower_stiffness>{kl}</lower_stiffness><lower_limit>{ql}</lower_limit>
<damping>{d}</damping><transition>{t}</transition></CoordinateLimitForce>"""
    f = clf.format(n="hip_limit", c="hip", ku=2.0, qu=30, kl=5.0, ql=-20, d=0.05, t=10) + \
        clf.format(n="slide_limit", c="slide", ku=300.0, qu=0.1, kl=100.0, ql=-0.1, d=5.0, t=0.08) + \
        muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0))]) + \
        muscle("m2", [("a", (-0.03, -0.1, 0.0)), ("b", (-0.02, -0.2, 0.0))])
    return model("coordinate_limit_force", [body("a"), body("b", 0.5)], j, f)


def m_actuators():
    j = [joint("PinJoint", "hip", "/ground", "/bodyset/a", [coord("hip", 0.2)], pt=(0, 1.0, 0), po=(0.2, 0.1, 0)),
         joint("UniversalJoint", "knee", "/bodyset/a", "/bodyset/b", [coord("kx"), coord("ky", 0.1)], pt=(0, -0.4, 0)),
         joint("SliderJoint", "slide", "/bodyset/b", "/bodyset/c", [coord("slide", 0.05, (-0.3, 0.3))],
               pt=(0, -0.3, 0), po=(0, 0.5, 0.2))]
    f = """<CoordinateActuator name="hip_act"><coordinate>hip</coordinate><optimal_force>50</optimal_force>
<min_control>-Inf</min_control><max_control>Inf</max_control></CoordinateActuator>
<CoordinateActuator name="slide_act"><coordinate>slide</coordinate><optimal_force>10</optimal_force>
<min_control>-1</min_control><max_control>2</max_control></CoordinateActuator>
<PointActuator name="push_local"><body>b</body><point>0.02 -0.1 0.03</point><point_is_global>false</point_is_global>
<direction>1 0.5 0</direction><force_is_global>false</force_is_global><optimal_force>20</optimal_force></PointActuator>
<PointActuator name="push_global"><body>c</body><point>0.1 0.3 0.05</point><point_is_global>true</point_is_global>
<direction>0 1 1</direction><force_is_global>true</force_is_global></PointActuator>
<TorqueActuator name="twist_global"><bodyA>b</bodyA><bodyB>ground</bodyB><axis>0.2 0.1 1</axis>
<torque_is_global>true</torque_is_global></TorqueActuator>
<TorqueActuator name="twist_local"><bodyA>c</bodyA><bodyB>a</bodyB><axis>1 0 0.3</axis>
<torque_is_global>false</torque_is_global><optimal_force>5</optimal_force></TorqueActuator>""" + \
        muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0))])
    return model("actuators", [body("a"), body("b", 0.6), body("c", 0.4)], j, f)


def m_three_rotations():
    # Three rotations driven by one coordinate (as Rajagopal2016's walker knee): OpenSim 4.6's
    # inverse dynamics gives a Coriolis term that disagrees with the derivatives of its own M.
    sp = spline("SimmSpline", [-1.5, -0.5, 0.2, 0.9, 1.5], [0.1, -0.2, 0.3, 0.0, -0.1])
    sp2 = spline("SimmSpline", [-1.5, -0.5, 0.2, 0.9, 1.5], [0.05, 0.1, -0.2, 0.1, 0.3])
    axes = {"rotation1": ("k", (1, 0, 0), linear()), "rotation2": ("k", (0, 0, 1), sp),
            "rotation3": ("k", (0, 1, 0), sp2),
            "translation1": ("k", (0, 1, 0), spline("SimmSpline", [-1.5, 0.0, 1.5], [0.01, -0.02, 0.015]))}
    j = [custom("knee", axes, [coord("k", 0.3)], pt=(0, 1.0, 0), ct=(0, 0.2, 0)),
         joint("PinJoint", "pin", "/bodyset/a", "/bodyset/b", [coord("pin_z")], pt=(0, -0.4, 0))]
    f = muscle("m1", [("ground", (0.1, 1.2, 0.0)), ("a", (0.04, -0.3, 0.0))])
    return model("three_rotations", [body("a"), body("b", 0.5)], j, f)


MODELS = {
    "universal_joint": m_universal, "gimbal_joint": m_gimbal, "ball_joint": m_ball, "planar_joint": m_planar,
    "free_joint": m_free, "multiplier_function": m_multiplier, "polynomial_function": m_polynomial,
    "natural_cubic_spline": m_natural, "piecewise_linear_function": m_piecewise, "locked_prescribed": m_locked,
    "coordinate_coupler": m_coupler, "coordinate_limit_force": m_limit, "actuators": m_actuators,
    "three_rotations": m_three_rotations,
}


def record(path, states, rng):
    osm = OsimModel(path)
    m = osm.model
    s = osm.state
    dep = set(osm.couplers)
    locked = set()
    for n in osm.names:
        c = osm.coords.get(n)
        if c.get_locked() or c.get_prescribed():
            locked.add(n)
    names = [n for n in osm.names if n not in dep and n not in locked]
    clfs = []
    acts = []
    fs = m.getForceSet()
    for i in range(fs.getSize()):
        f = fs.get(i)
        if osim.CoordinateLimitForce.safeDownCast(f) is not None:
            clfs.append(osim.CoordinateLimitForce.safeDownCast(f))
        a = osim.ScalarActuator.safeDownCast(f)
        if a is not None and osim.Muscle.safeDownCast(f) is None:
            acts.append(a)
    out = []
    for _ in range(states):
        q = []
        for n in names:
            c = osm.coords.get(n)
            q.append(rng.uniform(c.getRangeMin(), c.getRangeMax()))
        q = np.array(q)
        qd = rng.uniform(-2.0, 2.0, len(names))
        M, cc, g = osm.dynamics(names, q, qd)
        ms = osm.muscles_at(names, q)
        rec = {"q": q.tolist(), "qd": qd.tolist(), "M": M.tolist(), "c": cc.tolist(), "g": g.tolist(),
               "c_from_M": coriolis_from_mass_matrix(osm, names, q, qd).tolist(),
               "lengths": [x["length"] for x in ms], "arms": [np.asarray(x["arms"]).tolist() for x in ms]}
        J, _ = osm.set_state(names, q, qd)
        m.realizeVelocity(s)
        rec["limit_forces"] = {f.getName(): f.calcLimitForce(s) for f in clfs}
        # Actuators: ID with the actuator alone on at actuation 1, minus ID without it.
        ids = osim.InverseDynamicsSolver(m)
        zero = osim.Vector(osm.nu, 0.0)
        J, _ = osm.set_state(names, q, np.zeros(len(q)))
        t0 = ids.solve(s, zero)
        base = np.array([t0.get(i) for i in range(t0.size())])
        dirs = {}
        for a in acts:
            a.setAppliesForce(s, True)
            a.overrideActuation(s, True)
            a.setOverrideActuation(s, 1.0)
            t1 = ids.solve(s, zero)
            a.overrideActuation(s, False)
            a.setAppliesForce(s, False)
            applied = base - np.array([t1.get(i) for i in range(t1.size())])
            dirs[a.getName()] = (J.T @ applied).tolist()
        rec["actuators"] = dirs
        out.append(rec)
    return {"coordinates": names, "muscles": [mu.getName() for mu in osm.muscles], "states": out}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(REPO, "tests", "data", "opensim", "elements"))
    ap.add_argument("--states", type=int, default=6)
    ap.add_argument("--seed", type=int, default=31)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    rng = np.random.default_rng(a.seed)
    ref = {"written_by": f"OpenSim {osim.__version__} via tools/crosscheck/opensim_elements.py", "models": {}}
    cwd = os.getcwd()
    for name, make in MODELS.items():
        path = os.path.join(a.out, name + ".osim")
        with open(path, "w") as fh:
            fh.write(make())
        os.chdir(a.out)  # keep opensim.log out of the repository's root
        try:
            ref["models"][name] = record(path, a.states, rng)
        finally:
            os.chdir(cwd)
        print(f"{name}: {len(ref['models'][name]['coordinates'])} coordinates, {a.states} states")
    log = os.path.join(a.out, "opensim.log")
    if os.path.exists(log):
        os.remove(log)
    with open(os.path.join(a.out, "reference.json"), "w") as fh:
        json.dump(ref, fh, indent=1)
        fh.write("\n")


if __name__ == "__main__":
    main()
