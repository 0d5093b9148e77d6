"""Synthetic in-shoe pressure films: four loaded regions (heel, forefoot, hallux, lesser toes)
whose summed force equals the foot's vertical force (times a known film gain) and whose centre
of pressure follows the foot's COP.

The film is a grid of ``rows × cols`` sensels (row 0 at the toe end, as Tekscan exports), fixed
under the foot with a small, known offset and rotation (the truth of the three-point
calibration). Sensels ahead of the MTP line lie under the toes. Regions are Gaussian blobs whose
1 %-of-peak contours do not touch, so a 1 %-of-maximum region growing separates them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .walker import Geometry

__all__ = ["FilmLayout", "film_layout", "film_frames", "REGIONS"]

REGIONS = ("heel", "forefoot", "hallux", "toes")


@dataclass(frozen=True)
class FilmLayout:
    rows: int
    cols: int
    pitch: float
    film_to_foot: np.ndarray      # (3, 3) planar homogeneous transform, film (u, v) → foot (x, y)
    centres: dict                 # region -> (x, y) in the foot frame (m)
    sigma: dict                   # region -> (sx, sy) m
    mask: np.ndarray              # (rows, cols) bool: sensel exists
    xy: np.ndarray                # (rows, cols, 2) sensel centres in the foot frame (m)


def film_layout(geo: Geometry, side: str, *, rows: int = 60, cols: int = 20, pitch: float = 0.00508,
                angle_deg: float = 3.0, offset=(0.004, -0.003)) -> FilmLayout:
    lat = 1.0 if side == "left" else -1.0
    th = np.deg2rad(angle_deg) * lat
    heel_end = geo.heel[0] - 0.012
    # film (u along the foot from the heel end, v to the left) → foot frame
    T = np.array([[np.cos(th), -np.sin(th), heel_end + offset[0]],
                  [np.sin(th), np.cos(th), offset[1] * lat],
                  [0, 0, 1.0]])
    r = np.arange(rows)
    c = np.arange(cols)
    u = (rows - 1 - r)[:, None] * pitch + 0.5 * pitch + 0 * c[None, :]
    v = (c[None, :] - (cols - 1) / 2) * pitch + 0 * r[:, None]
    xy = np.einsum("ij,rcj->rci", T[:2, :2], np.stack([u, v], -1)) + T[:2, 2]
    # insole outline: narrower at the heel, widest at the forefoot, rounded toe end
    frac = u / (rows * pitch)
    half = (cols / 2) * pitch * np.where(frac < 0.35, 0.70 + 0.5 * frac, np.where(frac < 0.85, 0.875 + 0.1 * frac, 0.96 - 1.6 * (frac - 0.85)))
    mask = np.abs(v) <= half
    mx = geo.mtp[0]
    centres = {"heel": (geo.heel[0] + 0.026, 0.0), "forefoot": (mx - 0.02, 0.004 * lat),
               "hallux": (mx + 0.045, -0.022 * lat), "toes": (mx + 0.040, 0.030 * lat)}
    # hallux and lesser toes: their 1 %-of-peak contours (3.03 σ) stay 12 mm apart, so the
    # region growing separates them even when both are loaded alike; 4.5 and 4 cm ahead of the
    # MTP joint (3–4 cm before stop 29 moved the joint back: beyond 80 % of the film either way)
    sigma = {"heel": (0.016, 0.013), "forefoot": (0.009, 0.022), "hallux": (0.0065, 0.0065),
             "toes": (0.005, 0.007)}
    return FilmLayout(rows, cols, pitch, T, centres, sigma, mask, xy)


def region_weights(cop_x: np.ndarray, layout: FilmLayout) -> np.ndarray:
    """Share of the load on each region (n, 4) so that the weighted centroid's x is ``cop_x``
    (foot frame), within the span the regions allow; hallux : toes = 80 : 20."""
    x = {k: v[0] for k, v in layout.centres.items()}
    x_tg = 0.8 * x["hallux"] + 0.2 * x["toes"]
    cx = np.clip(cop_x, x["heel"], x_tg)
    rear = cx <= x["forefoot"]
    w_heel = np.where(rear, (x["forefoot"] - cx) / (x["forefoot"] - x["heel"]), 0.0)
    w_tg = np.where(rear, 0.0, (cx - x["forefoot"]) / (x_tg - x["forefoot"]))
    w_ff = 1.0 - w_heel - w_tg
    return np.column_stack([w_heel, w_ff, 0.8 * w_tg, 0.2 * w_tg])


def film_frames(fz: np.ndarray, cop_foot: np.ndarray, layout: FilmLayout, *, gain: float = 1.0,
                noise_threshold: float = 100.0) -> np.ndarray:
    """Pressure frames (n, rows, cols) in Pa.

    Parameters
    ----------
    fz : (n,) N, the foot's vertical force (0 in swing).
    cop_foot : (n, 2) m, the foot's COP in the foot frame (NaN in swing).
    gain : float
        Film sensitivity: the film's summed force is ``gain · fz`` (the pressure stage
        calibrates it back to the plate).
    noise_threshold : float
        Pa: sensels below it read zero (0.1 kPa by default).
    """
    cx = np.nan_to_num(cop_foot[:, 0])
    cy = np.nan_to_num(cop_foot[:, 1])
    w = region_weights(cx, layout)                                # (n, 4)
    xy = layout.xy
    cen = np.array([layout.centres[k] for k in REGIONS])          # (4, 2)
    sig = np.array([layout.sigma[k] for k in REGIONS])
    shift_y = cy - w @ cen[:, 1]
    blobs = []
    for i in range(4):
        dx = (xy[..., 0] - cen[i, 0]) / sig[i, 0]
        base = xy[..., 1][None] - cen[i, 1] - shift_y[:, None, None]
        g = np.exp(-0.5 * (dx[None] ** 2 + (base / sig[i, 1]) ** 2)) * layout.mask
        blobs.append(g / np.maximum(g.sum(axis=(1, 2), keepdims=True), 1e-300))
    area = layout.pitch ** 2
    force = gain * np.clip(fz, 0, None)
    p = sum(w[:, i, None, None] * blobs[i] for i in range(4)) * (force / area)[:, None, None]
    # a film reads nothing below its noise threshold; the force left out is restored by
    # rescaling each frame, so the summed force stays exactly gain·Fz
    total = p.sum(axis=(1, 2))
    p[p < noise_threshold] = 0.0
    kept = p.sum(axis=(1, 2))
    p *= np.divide(total, kept, out=np.zeros_like(total), where=kept > 0)[:, None, None]
    return p.astype(np.float32)
