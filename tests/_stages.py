"""Small stages the tests build, and the XformCache oracle for their world transforms."""
from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom

import hierusd


def usd_worlds(stage, time=None):
    """The oracle: a plain loop over PrimRange with XformCache, column form."""
    tc = Usd.TimeCode.Default() if time is None else Usd.TimeCode(time)
    cache = UsdGeom.XformCache(tc)
    return {str(p.GetPath()): np.array(cache.GetLocalToWorldTransform(p)).T
            for p in Usd.PrimRange.Stage(stage, Usd.TraverseInstanceProxies())}


def robot_arm(theta=(0.0, 90.0, 0.0)):
    """The notes' robot arm: /Arm [rotateY]; /Arm/Lower [translate(0,2,0), rotateZ]; /Arm/Lower/Upper [translate(0,5,0), rotateZ]."""
    stage = hierusd.new_stage(default_prim=None)
    arm = UsdGeom.Xform.Define(stage, "/Arm")
    arm.AddRotateYOp().Set(theta[0])
    lower = UsdGeom.Xform.Define(stage, "/Arm/Lower")
    lower.AddTranslateOp().Set(Gf.Vec3d(0, 2, 0))
    lower.AddRotateZOp().Set(theta[1])
    upper = UsdGeom.Xform.Define(stage, "/Arm/Lower/Upper")
    upper.AddTranslateOp().Set(Gf.Vec3d(0, 5, 0))
    upper.AddRotateZOp().Set(theta[2])
    return stage


def make_stage(path, up_axis="Y", *, animated=False, offset=(3.0, 1.0, -2.0)):
    """A small asset: a red cube and a blue sphere away from the origin (so centring matters)."""
    from pxr import Gf, UsdGeom

    from hierusd.usd.stageio import new_stage, save_stage

    stage = new_stage(up_axis=up_axis)
    cube = UsdGeom.Cube.Define(stage, "/World/Box")
    cube.AddTranslateOp().Set(Gf.Vec3d(*offset))
    cube.GetDisplayColorAttr().Set([(0.8, 0.1, 0.1)])
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.GetRadiusAttr().Set(0.6)
    op = ball.AddTranslateOp()
    up = (0.0, 1.6, 0.0) if up_axis == "Y" else (0.0, 0.0, 1.6)
    if animated:
        stage.SetStartTimeCode(1)
        stage.SetEndTimeCode(9)
        op.Set(Gf.Vec3d(*np.add(offset, up)), 1)
        op.Set(Gf.Vec3d(*np.add(offset, np.multiply(up, 3))), 9)
    else:
        op.Set(Gf.Vec3d(*np.add(offset, up)))
    ball.GetDisplayColorAttr().Set([(0.1, 0.2, 0.9)])
    mark = UsdGeom.Cube.Define(stage, "/World/Marker")  # off-axis, so every view differs
    mark.AddTranslateOp().Set(Gf.Vec3d(offset[0] + 1.4, offset[1], offset[2] + 0.5))
    mark.AddScaleOp().Set(Gf.Vec3f(0.4, 0.4, 0.4))
    mark.GetDisplayColorAttr().Set([(0.1, 0.8, 0.2)])
    save_stage(stage, path)
    return Path(path)
