"""Stages the inspection tests write for themselves: every xformOp feature, instancing, PointInstancers."""
from __future__ import annotations

from pathlib import Path

FEATURES_USDA = """#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Y"
    metersPerUnit = 1
    startTimeCode = 1
    endTimeCode = 25
)

class "Chair"
{
    def Xform "Leg"
    {
        double3 xformOp:translate = (0.25, -0.5, 0.25)
        float xformOp:rotateZ = 12.5
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]
    }
}

class "Room"
{
    def Xform "Bed"
    {
        double3 xformOp:translate = (1, 0, 2)
        float xformOp:rotateY = 30
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]

        def Xform "Pillow"
        {
            float3 xformOp:scale = (0.5, 0.2, 0.3)
            uniform token[] xformOpOrder = ["xformOp:scale"]
        }

        def Xform "Lamp"
        {
            matrix4d xformOp:transform = ( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (7, 8, 9, 1) )
            uniform token[] xformOpOrder = ["!resetXformStack!", "xformOp:transform"]
        }
    }

    def Xform "Seat" (
        instanceable = true
        references = </Chair>
    )
    {
        double3 xformOp:translate = (-1, 0, 0.5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}

def Xform "World"
{
    def Xform "Hotel"
    {
        double3 xformOp:translate = (0, 0, -3)
        uniform token[] xformOpOrder = ["xformOp:translate"]

        def Xform "Room_1" (
            instanceable = true
            references = </Room>
        )
        {
            double3 xformOp:translate = (10, 0, 0)
            uniform token[] xformOpOrder = ["xformOp:translate"]
        }

        def Xform "Room_2" (
            instanceable = true
            references = </Room>
        )
        {
            double3 xformOp:translate = (20, 0, 0)
            float xformOp:rotateY = 90
            float3 xformOp:scale = (2, 2, 2)
            uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY", "xformOp:scale"]
        }
    }

    def Xform "Ops"
    {
        float3 xformOp:rotateXYZ = (10, 20, 30)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]

        def Xform "EulerXYZ"
        {
            float3 xformOp:rotateXYZ = (30, 60, 90)
            uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
        }

        def Xform "EulerXZY"
        {
            double3 xformOp:rotateXZY = (30, 60, 90)
            uniform token[] xformOpOrder = ["xformOp:rotateXZY"]
        }

        def Xform "EulerYXZ"
        {
            half3 xformOp:rotateYXZ = (30, 60, 90)
            uniform token[] xformOpOrder = ["xformOp:rotateYXZ"]
        }

        def Xform "EulerYZX"
        {
            float3 xformOp:rotateYZX = (-15, 45, 170)
            uniform token[] xformOpOrder = ["xformOp:rotateYZX"]
        }

        def Xform "EulerZXY"
        {
            float3 xformOp:rotateZXY = (5, -75, 33)
            uniform token[] xformOpOrder = ["xformOp:rotateZXY"]
        }

        def Xform "EulerZYX"
        {
            float3 xformOp:rotateZYX = (100, 200, 300)
            uniform token[] xformOpOrder = ["xformOp:rotateZYX"]
        }


        def Xform "Single"
        {
            double xformOp:rotateX = 33
            half xformOp:rotateY = 12
            float xformOp:rotateZ = -48.25
            uniform token[] xformOpOrder = ["xformOp:rotateX", "xformOp:rotateY", "xformOp:rotateZ"]
        }

        def Xform "Axes"
        {
            double xformOp:translateX = 1.5
            float xformOp:translateY = -2
            double xformOp:translateZ = 0.25
            float xformOp:scaleX = 2
            double xformOp:scaleY = 0.5
            float xformOp:scaleZ = -1
            uniform token[] xformOpOrder = ["xformOp:translateX", "xformOp:translateY", "xformOp:translateZ", "xformOp:scaleX", "xformOp:scaleY", "xformOp:scaleZ"]
        }

        def Xform "Pivot"
        {
            double3 xformOp:translate = (0, 2, 0)
            float3 xformOp:translate:pivot = (0, 0.75, 0)
            float3 xformOp:rotateXYZ = (40, 25, 0)
            float3 xformOp:scale = (1, 3, 1)
            uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:translate:pivot", "xformOp:rotateXYZ", "xformOp:scale", "!invert!xformOp:translate:pivot"]
        }

        def Xform "Inverted"
        {
            float xformOp:rotateZ:hinge = 35
            float3 xformOp:rotateXYZ:spin = (10, -20, 30)
            quatd xformOp:orient:q = (0.9, 0.1, -0.3, 0.3)
            float3 xformOp:scale:s = (2, 4, 0.5)
            matrix4d xformOp:transform:m = ( (1, 0.5, 0, 0), (0, 1, 0, 0), (0, 0.25, 2, 0), (1, 2, 3, 1) )
            uniform token[] xformOpOrder = ["!invert!xformOp:rotateZ:hinge", "!invert!xformOp:rotateXYZ:spin", "!invert!xformOp:orient:q", "!invert!xformOp:scale:s", "!invert!xformOp:transform:m"]
        }

        def Xform "Orients"
        {
            quatf xformOp:orient = (0.70710677, 0.70710677, 0, 0)
            quatd xformOp:orient:d = (0.5, 0.5, 0.5, 0.5)
            quath xformOp:orient:h = (0.8, 0, 0.6, 0)
            quatd xformOp:orient:odd = (0.5, 1, 0, 0)
            uniform token[] xformOpOrder = ["xformOp:orient", "xformOp:orient:d", "xformOp:orient:h", "xformOp:orient:odd"]
        }

        def Xform "Sheared"
        {
            matrix4d xformOp:transform = ( (1, 0, 0, 0), (0.5, 1, 0, 0), (0, 0, 1, 0), (4, 5, 6, 1) )
            uniform token[] xformOpOrder = ["xformOp:transform"]
        }

        def Xform "Anim"
        {
            float xformOp:rotateY.timeSamples = {
                1: 0,
                25: 360,
            }
            double3 xformOp:translate.timeSamples = {
                1: (0, 0, 0),
                13: (6, 0, 0),
                25: (6, 12, 0),
            }
            quatf xformOp:orient.timeSamples = {
                1: (1, 0, 0, 0),
                25: (-0.38268343, 0.9238795, 0, 0),
            }
            double3 xformOp:translate = (100, 100, 100)
            uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateY", "xformOp:orient"]
        }

        def Xform "Reset"
        {
            double3 xformOp:translate = (1, 2, 3)
            float3 xformOp:scale = (2, 2, 2)
            uniform token[] xformOpOrder = ["!resetXformStack!", "xformOp:translate", "xformOp:scale"]

            def Xform "Child"
            {
                double3 xformOp:translate = (0, 1, 0)
                uniform token[] xformOpOrder = ["xformOp:translate"]
            }
        }

        def Xform "ResetMiddle"
        {
            double3 xformOp:translate:a = (9, 9, 9)
            double3 xformOp:translate:b = (0, 0, 4)
            uniform token[] xformOpOrder = ["xformOp:translate:a", "!resetXformStack!", "xformOp:translate:b"]
        }

        def Scope "Scoped"
        {
            double3 xformOp:translate = (50, 50, 50)
            uniform token[] xformOpOrder = ["xformOp:translate"]

            def Cube "Box"
            {
                double3 xformOp:translate = (0, 0, 1)
                uniform token[] xformOpOrder = ["xformOp:translate"]
            }
        }

        def Xform "Gaps"
        {
            double3 xformOp:translate = (1, 1, 1)
            double3 xformOp:scale
            uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:translate:absent", "xformOp:scale"]
        }

        def Xform "NoOps"
        {
        }
    }

    def PointInstancer "Crowd"
    {
        double3 xformOp:translate = (0, 5, 0)
        float xformOp:rotateZ = 90
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZ"]
        int[] protoIndices = [0, 1, 0, 1]
        point3f[] positions = [(0, 0, 0), (1, 0, 0), (0, 2, 0), (3, 3, 3)]
        quath[] orientations = [(1, 0, 0, 0), (0.7071, 0, 0.7071, 0), (0.9238795, 0.3826834, 0, 0), (0.5, 0.5, 0.5, 0.5)]
        float3[] scales = [(1, 1, 1), (2, 2, 2), (1, 0.5, 1), (0.25, 0.25, 4)]
        int64[] ids = [10, 11, 12, 13]
        rel prototypes = [</World/Crowd/Protos/Ball>, </World/Crowd/Protos/Block>]

        def Scope "Protos"
        {
            def Sphere "Ball"
            {
                double3 xformOp:translate = (0, 0.5, 0)
                uniform token[] xformOpOrder = ["xformOp:translate"]
            }

            def Cube "Block"
            {
                float3 xformOp:scale = (1, 2, 1)
                uniform token[] xformOpOrder = ["xformOp:scale"]
            }
        }
    }
}
"""

TIMES = (None, 0.0, 1.0, 7.3, 13.0, 19.5, 25.0, 30.0)


def write_features(folder: Path) -> Path:
    path = Path(folder) / "features.usda"
    path.write_text(FEATURES_USDA)
    return path


def build_big(path: Path, n: int, proto_size: int = 10, depth: int = 12) -> int:
    """
    A stage of about `n` prims (instance proxies counted): half of them in instanced rooms of `proto_size`
    prims, half in non-instanced chains `depth` deep. Written with Sdf in one ChangeBlock. Returns the count.
    """
    from pxr import Gf, Sdf, Vt

    layer = Sdf.Layer.CreateNew(str(path))
    count = 1  # /World
    with Sdf.ChangeBlock():
        layer.defaultPrim = "World"
        layer.pseudoRoot.SetInfo("upAxis", "Y")
        layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)

        def xf(parent, name, t=None, r=None, s=None, spec=Sdf.SpecifierDef):
            p = Sdf.PrimSpec(parent, name, spec, "Xform")
            order = []
            if t is not None:
                Sdf.AttributeSpec(p, "xformOp:translate", Sdf.ValueTypeNames.Double3).default = Gf.Vec3d(*t)
                order.append("xformOp:translate")
            if r is not None:
                Sdf.AttributeSpec(p, "xformOp:rotateXYZ", Sdf.ValueTypeNames.Float3).default = Gf.Vec3f(*r)
                order.append("xformOp:rotateXYZ")
            if s is not None:
                Sdf.AttributeSpec(p, "xformOp:scale", Sdf.ValueTypeNames.Float3).default = Gf.Vec3f(*s)
                order.append("xformOp:scale")
            if order:
                Sdf.AttributeSpec(p, "xformOpOrder", Sdf.ValueTypeNames.TokenArray,
                                  variability=Sdf.VariabilityUniform).default = Vt.TokenArray(order)
            return p

        world = xf(layer.pseudoRoot, "World")
        proto = xf(layer.pseudoRoot, "Room", spec=Sdf.SpecifierClass)
        parent = proto
        for i in range(proto_size - 1):  # a short chain and siblings inside the prototype
            p = xf(parent if i % 3 else proto, f"Part_{i}", t=(i, 0.5, 0), r=(0, i * 10, 0), s=(1, 1.5, 1))
            parent = p
        n_rooms = max(1, (n // 2) // proto_size)
        hotel = xf(world, "Hotel")
        count += 1
        for i in range(n_rooms):
            p = xf(hotel, f"Room_{i}", t=(i * 3.0, 0, 0), r=(0, i % 360, 0))
            p.referenceList.Prepend(Sdf.Reference(primPath="/Room"))
            p.instanceable = True
        count += n_rooms * proto_size
        chains = xf(world, "Chains")
        count += 1
        k = 0
        while count < n:
            parent = xf(chains, f"C_{k}", t=(0, 0, k))
            count += 1
            k += 1
            for d in range(min(depth - 1, n - count)):
                parent = xf(parent, f"L{d}", t=(0, 1, 0), r=(0, 0, 7.5), s=(1.01, 1, 1))
                count += 1
    layer.Save()
    return count
