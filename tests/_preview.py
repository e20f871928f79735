"""The UsdPreviewSurface specification's formulas, written in numpy for the tests (an oracle, not our code)."""
import math

import numpy as np


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def direct(n, v, l, e, diffuse, specular, metallic, rough, cc, ccr, ior, occ, use_spec):
    """One light, as the specification and Storm's previewSurface describe it (numpy, no shortcuts)."""
    h = unit(l + v)
    nl, nv, nh, vh = max(n @ l, 0.0), max(n @ v, 0.0), max(n @ h, 0.0), max(v @ h, 0.0)
    if nl <= 0:
        return np.zeros(3)
    fres = (1.0 - vh) ** 5

    def lobe(f0, f90, r):
        a = max(r, 0.001) ** 2
        d = a * a / (math.pi * (nh * nh * (a * a - 1) + 1) ** 2)
        k = a / 2
        g = nv / (nv * (1 - k) + k) * nl / (nl * (1 - k) + k)
        f = f0 + (f90 - f0) * fres
        return f * d * g / (4 * nl * nv) if nv > 0 else np.zeros(3), f

    r2 = ((1 - ior) / (1 + ior)) ** 2
    diffuse = np.asarray(diffuse, dtype=np.float64)
    if use_spec:
        f0, f90, kd = np.asarray(specular, np.float64), np.ones(3), diffuse / math.pi
    else:
        sc = 1 + (diffuse - 1) * metallic
        f0, f90, kd = r2 * sc + (sc - r2 * sc) * metallic, sc, diffuse / math.pi * (1 - metallic)
    s1, f = lobe(f0, f90, rough)
    s2 = cc * lobe(np.full(3, r2), np.ones(3), ccr)[0] if cc > 0 else np.zeros(3)
    kd = kd * (1 - f)
    return occ * nl * (kd + s1 + s2) * np.asarray(e, np.float64)
