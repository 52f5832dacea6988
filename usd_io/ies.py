"""IES LM-63 photometric profiles (the 1995 and 2002 formats), for UsdLux ShapingAPI.

``parse_ies(text)`` / ``load_ies(path)`` read a file into an :class:`IesProfile`: its
vertical angles (degrees, 0 = nadir), its horizontal angles expanded by the file's
symmetry to the full turn 0..360, and the candela table ``candela[h, v]`` (already
multiplied by the candela multiplier, the ballast factor and the ballast-lamp
photometric factor, as Cycles' and hdEmbree's readers do). Any problem is an
:class:`IesError` whose message says what is wrong; the light loader prefixes the prim,
attribute and file.

Supported: ``TILT=NONE``; photometric type C (1), the usual one for architectural
luminaires. Vertical angles run 0..90 (nothing above the horizontal plane), 90..180
(nothing below it) or 0..180. Horizontal angles, by LM-63's symmetries:

* one angle (0): rotationally symmetric;
* 0..90: symmetric in each quadrant (mirrored about the 0-180 and 90-270 planes);
* 0..180: bilaterally symmetric about the 0-180 plane;
* 90..270 (LM-63-2002): bilaterally symmetric about the 90-270 plane;
* 0..360 (a last angle short of 360 wraps round to the 0 plane).

Types A and B (floodlight photometry, which LM-63 itself leaves to other documents to
define) and TILT data are rejected with a message saying so.

**Evaluation** (:meth:`IesProfile.candela_at`): bilinear in (vertical, horizontal)
angle between the file's own angles, exactly what the GPU table lookup
(``glsl/include/ies.glsl``) computes; 0 outside the vertical range the file covers.

**Power** (:meth:`IesProfile.mean_intensity`): the exact integral of that bilinear
interpolant over the sphere, divided by 4 pi: the mean intensity, i.e. the luminous
flux / 4 pi. ``ies:normalize`` divides by it, so a light whose unshaped intensity is the
same every way (a point or sphere light) keeps its total power exactly. hdEmbree divides
a table that covers only one hemisphere by 2 pi instead (its comment: "matches Karma &
RIS"), which halves the total power of such a normalized downlight.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

__all__ = ["IesError", "IesProfile", "parse_ies", "load_ies"]

_ANGLE_TOLERANCE = 1e-3  # degrees: how close a range end must be to 0, 90, 180, 360


class IesError(ValueError):
    """A malformed or unsupported IES file; the message says what is wrong."""


@dataclass(frozen=True, eq=False)
class IesProfile:
    """``vertical`` (V,) and ``horizontal`` (H,) angles in degrees, ascending, the
    horizontal ones spanning exactly 0..360; ``candela`` (H, V) in cd."""

    vertical: np.ndarray
    horizontal: np.ndarray
    candela: np.ndarray
    header: str = ""

    def candela_at(self, vertical_deg, horizontal_deg) -> np.ndarray:
        """Bilinear intensity towards (vertical, horizontal) angles in degrees (arrays
        broadcast); the horizontal angle is taken modulo 360; 0 outside the vertical
        range of the table (its ends included in it)."""
        v = np.asarray(vertical_deg, dtype=np.float64)
        h = np.mod(np.asarray(horizontal_deg, dtype=np.float64), 360.0)
        v, h = np.broadcast_arrays(v, h)
        iv, tv = _bracket(self.vertical, v)
        ih, th = _bracket(self.horizontal, h)
        c = self.candela
        lo = c[ih, iv] * (1 - tv) + c[ih, iv + 1] * tv
        hi = c[ih + 1, iv] * (1 - tv) + c[ih + 1, iv + 1] * tv
        out = lo * (1 - th) + hi * th
        inside = (v >= self.vertical[0]) & (v <= self.vertical[-1])
        return np.where(inside, out, 0.0)

    def mean_intensity(self) -> float:
        """``∫ I dω / 4π`` of the bilinear interpolant, integrated exactly cell by cell:
        in each cell the intensity is bilinear in (θ, φ) and dω = sin θ dθ dφ, so the
        θ integrals of (1 - t) sin θ and t sin θ have closed forms."""
        t = np.radians(self.vertical)
        p = np.radians(self.horizontal)
        t0, t1 = t[:-1], t[1:]
        dt = t1 - t0
        # ∫ t sinθ dθ and ∫ (1 - t) sinθ dθ over each vertical interval, t = (θ - θ0) / Δθ
        upper = -np.cos(t1) + (np.sin(t1) - np.sin(t0)) / dt
        lower = (np.cos(t0) - np.cos(t1)) - upper
        dp = np.diff(p)
        c = self.candela
        # the φ direction is linear: each horizontal edge carries half the cell's width
        per_row = c[:, :-1] @ lower + c[:, 1:] @ upper  # (H,) ∫ I(θ) sinθ dθ along each horizontal angle
        total = float(0.5 * (per_row[:-1] + per_row[1:]) @ dp)
        return total / (4.0 * math.pi)

    def packed_angles(self) -> tuple[np.ndarray, np.ndarray]:
        """The angles in radians, as the GPU table holds them."""
        return np.radians(self.vertical), np.radians(self.horizontal)


def _bracket(angles: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Interval index i (angles[i] <= x <= angles[i + 1], clamped into the table) and the
    fraction of x across it, clipped to [0, 1]."""
    i = np.clip(np.searchsorted(angles, x, side="right") - 1, 0, len(angles) - 2)
    span = angles[i + 1] - angles[i]
    t = np.divide(x - angles[i], span, out=np.zeros_like(x), where=span > 0)
    return i, np.clip(t, 0.0, 1.0)


def load_ies(path: str) -> IesProfile:
    """Read and parse an IES file (IesError when it cannot be read or parsed)."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise IesError(f"cannot read the file ({exc.strerror or exc})") from None
    return parse_ies(raw.decode("latin-1"))  # LM-63 is ASCII; keyword text may be 8-bit


def parse_ies(text: str) -> IesProfile:
    """An :class:`IesProfile` from the text of an LM-63 file."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if not lines or not lines[0].strip():
        raise IesError("empty file")
    header = lines[0].strip()
    if not header.upper().startswith(("IESNA", "IES:")):
        raise IesError(f"not an IES LM-63 file (first line {header[:40]!r}; expected e.g. 'IESNA:LM-63-2002')")
    tilt_at = next((i for i, line in enumerate(lines) if line.strip().upper().startswith("TILT")), None)
    if tilt_at is None:
        raise IesError("no TILT= line")
    tilt = lines[tilt_at].strip().split("=", 1)[-1].strip()
    if tilt.upper() != "NONE":
        raise IesError(f"TILT={tilt} is not supported (only TILT=NONE)")
    tokens = re.split(r"[\s,]+", " ".join(lines[tilt_at + 1:]).strip())
    try:
        numbers = [float(t) for t in tokens if t]
    except ValueError as exc:
        raise IesError(f"a non-numeric value in the photometric data ({exc})") from None
    if len(numbers) < 13:
        raise IesError(f"the photometric data ends after {len(numbers)} numbers (the two header lines need 13)")
    if not all(math.isfinite(x) for x in numbers):
        raise IesError("the photometric data holds a non-finite number")
    multiplier, n_vertical, n_horizontal, kind = numbers[2], numbers[3], numbers[4], numbers[5]
    ballast, ballast_lamp = numbers[10], numbers[11]
    if n_vertical != int(n_vertical) or n_horizontal != int(n_horizontal) or n_vertical < 2 or n_horizontal < 1:
        raise IesError(f"{n_vertical:g} vertical and {n_horizontal:g} horizontal angles: need integers, "
                       ">= 2 vertical and >= 1 horizontal")
    if kind != 1:
        name = {2: "B", 3: "A"}.get(int(kind), f"{kind:g}")
        raise IesError(f"photometric type {name} is not supported (only type C, 1)")
    nv, nh = int(n_vertical), int(n_horizontal)
    need = 13 + nv + nh + nv * nh
    if len(numbers) < need:
        raise IesError(f"{nv} vertical x {nh} horizontal angles need {need} numbers after TILT, "
                       f"the file has {len(numbers)}")
    if len(numbers) > need:
        raise IesError(f"{len(numbers) - need} numbers more than {nv} vertical x {nh} horizontal angles need")
    rest = np.array(numbers[13:], dtype=np.float64)
    vertical, horizontal = rest[:nv], rest[nv:nv + nh]
    candela = rest[nv + nh:].reshape(nh, nv) * (multiplier * ballast * ballast_lamp)
    if np.any(np.diff(vertical) <= 0) or np.any(np.diff(horizontal) <= 0):
        raise IesError("the vertical and horizontal angles must be strictly increasing")
    if (candela < 0).any():
        raise IesError("negative candela values (or a negative multiplier or ballast factor)")
    return IesProfile(_vertical_range(vertical), *_expand_horizontal(horizontal, candela), header=header)


def _near(a: float, b: float) -> bool:
    return abs(a - b) <= _ANGLE_TOLERANCE


def _vertical_range(vertical: np.ndarray) -> np.ndarray:
    first, last = vertical[0], vertical[-1]
    if not ((_near(first, 0) or _near(first, 90)) and (_near(last, 90) or _near(last, 180)) and last > first):
        raise IesError(f"vertical angles {first:g}..{last:g}: type C needs 0..90, 90..180 or 0..180")
    out = vertical.copy()
    out[0], out[-1] = round(first), round(last)
    return out


def _expand_horizontal(horizontal: np.ndarray, candela: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The horizontal angles and rows over the full turn 0..360, by the file's symmetry."""
    first, last = horizontal[0], horizontal[-1]
    if len(horizontal) == 1:
        if not _near(first, 0):
            raise IesError(f"a single horizontal angle must be 0, not {first:g}")
        return np.array([0.0, 360.0]), np.repeat(candela, 2, axis=0)
    if _near(first, 90) and _near(last, 270):  # symmetric about the 90-270 plane: I(h) = I(180 - h)
        h = np.concatenate([180.0 - horizontal[::-1], horizontal[1:], 540.0 - horizontal[::-1][1:]])
        rows = np.concatenate([candela[::-1], candela[1:], candela[::-1][1:]])
        return _crop_to_turn(h, rows)
    if not _near(first, 0):
        raise IesError(f"horizontal angles {first:g}..{last:g}: type C needs them to start at 0 (or run 90..270)")
    if _near(last, 90):  # quadrant symmetry: mirror about 90, then about 180
        horizontal = np.concatenate([horizontal, 180.0 - horizontal[::-1][1:]])
        candela = np.concatenate([candela, candela[::-1][1:]])
        last = 180.0
    if _near(last, 180):  # bilateral symmetry about the 0-180 plane
        h = np.concatenate([horizontal, 360.0 - horizontal[::-1][1:]])
        return _snap_ends(h), np.concatenate([candela, candela[::-1][1:]])
    if last > 180 and last < 360 - _ANGLE_TOLERANCE:  # a full turn short of its end: wrap to the 0 plane
        return np.append(horizontal, 360.0), np.concatenate([candela, candela[:1]])
    if _near(last, 360):
        return _snap_ends(horizontal.copy()), candela
    raise IesError(f"horizontal angles 0..{last:g}: type C needs them to end at 0, 90, 180 or 360")


def _crop_to_turn(h: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows at 0 and 360 interpolated (a node on a linear segment changes nothing) and
    everything outside 0..360 dropped; `h` ascending, covering 0..360."""
    ends = [np.array([np.interp(a, h, rows[:, j]) for j in range(rows.shape[1])]) for a in (0.0, 360.0)]
    inside = (h > _ANGLE_TOLERANCE) & (h < 360.0 - _ANGLE_TOLERANCE)
    return (np.concatenate([[0.0], h[inside], [360.0]]),
            np.concatenate([ends[0][None], rows[inside], ends[1][None]]))


def _snap_ends(h: np.ndarray) -> np.ndarray:
    h[0], h[-1] = 0.0, 360.0
    return h
