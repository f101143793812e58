"""The result of a hip inverse-dynamics run and its exports (frames CSV, JSON, ``.mot``).

Frames CSV (docs/conventions.md): ``time`` (s), ``hip_flexion``, ``hip_adduction``,
``hip_rotation`` (deg), ``force_x/y/z`` (N, force ON the femoral head in the femur frame,
right-hip frame), ``body_weight`` (N) — what ``arthroplan hip optimise --frames`` reads.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field

import numpy as np

from .model import Model
from .osim import osim_xml_text


@dataclass
class HipForcesResult:
    """Per-frame arrays (n = frames). Angles in degrees, forces in N, torques in N·m.

    hip_force_on_head_femur_N: (n, 3) eq. 3.16 force on the femoral head, femur frame.
    hip_moment_Nm: (n, 3) net hip moment about [flexion, adduction, internal rotation].
    reserve_torques_Nm: (n, 3) part of it the muscles could not produce (same axes).
    muscle_names / muscle_forces_N: every muscle of the static optimisation, (n, len(names)):
    the 23 hip units first (``engine.muscles.RECORDED_UNIT_SET``), then (``balance="leg"``) the 15 knee/ankle muscles.
    balance: joints the static optimisation balanced ("leg": hip + knee + ankle; "hip": eq. 3.14).
    grf_force_N / grf_cop_m: per side ``r``/``l`` (n, 3), ground frame (OpenSim: Y up).
    joint_torques: coordinate -> (n,) generalized force (N·m, or N for translations).
    support: (n, 2) contact flags (right, left) when the ground reactions were estimated.
    seat / seat_off_s: thighs on the seat (n, 2) and seat-off times (s), estimated or (measured
    plates, a chair without one) found from the data.
    """

    time_s: np.ndarray
    side: str
    hip_flexion_deg: np.ndarray
    hip_adduction_deg: np.ndarray
    hip_rotation_deg: np.ndarray
    hip_force_on_head_femur_N: np.ndarray
    hip_moment_Nm: np.ndarray
    reserve_torques_Nm: np.ndarray
    muscle_names: tuple[str, ...]
    muscle_forces_N: np.ndarray
    static_optimisation_converged: np.ndarray
    grf_source: str
    grf_force_N: dict[str, np.ndarray]
    grf_cop_m: dict[str, np.ndarray]
    support: np.ndarray | None
    joint_torques: dict[str, np.ndarray]
    #: the ground joint's generalized forces left after the ground reactions (N, N·m): zero for
    #: dynamically consistent data; with measured GRFs they show model/kinematics mismatch
    pelvis_residuals: dict[str, np.ndarray]
    coordinate_is_rotational: dict[str, bool]
    mass_kg: float
    body_weight_N: float
    model: Model
    cutoff_hz: float
    source: str = ""
    notes: list[str] = field(default_factory=list)
    balance: str = "leg"
    #: F_max source: "model" (the given .osim's muscles) or "generic" (Rajagopal × mass^(2/3))
    muscle_strengths: str = "generic"
    #: muscle paths: "model" (the given .osim's via-point paths) or "fit" (Rajagopal polynomial fit)
    muscle_geometry: str = "fit"
    #: (n, 2) thighs (right, left) on the seat, and the seat-off times (s), when estimated
    seat: np.ndarray | None = None
    seat_off_s: tuple[float, ...] = ()
    #: measured plates only: (n,) phase from the data ("seated", "rising", "standing", "sitting",
    #: ``engine.inverse.seat``) and the estimated seat reaction on each thigh, (n, 3) N ground
    phase: np.ndarray | None = None
    seat_force_N: dict[str, np.ndarray] | None = None

    @property
    def n_frames(self) -> int:
        return len(self.time_s)

    @property
    def hip_force_magnitude_bw(self) -> np.ndarray:
        return np.linalg.norm(self.hip_force_on_head_femur_N, axis=1) / self.body_weight_N

    def frames_columns(self) -> dict[str, np.ndarray]:
        """The frames columns (``engine.frames``): right-hip angles, N on the head."""
        from engine.frames import frames_columns

        return frames_columns(self.time_s, self.hip_flexion_deg, self.hip_adduction_deg, self.hip_rotation_deg,
                              self.hip_force_on_head_femur_N, self.body_weight_N)

    def frames_csv_text(self) -> str:
        """The frames CSV (docs/conventions.md)."""
        from engine.frames import frames_csv_text

        return frames_csv_text(self.frames_columns())

    def rise_peaks(self) -> list[tuple[float, float, float]]:
        """(seat-off s, peak hip force BW, its time s) of each rise: from seat-off to standing when
        the phases were found from measured plates, else in the second after seat-off."""
        bw = self.hip_force_magnitude_bw
        out = []
        for t in self.seat_off_s:
            k = int(np.searchsorted(self.time_s, t - 1e-9))
            if self.phase is not None:
                stop = k
                while stop < self.n_frames and self.phase[stop] == "rising":
                    stop += 1
            else:
                stop = int(np.searchsorted(self.time_s, t + 1.0))
            if stop > k:
                j = k + int(np.argmax(bw[k:stop]))
                out.append((float(t), float(bw[j]), float(self.time_s[j])))
        return out

    def summary(self) -> dict:
        mag = self.hip_force_magnitude_bw
        k = int(np.argmax(mag))
        return {
            "n_frames": self.n_frames,
            "peak_hip_force_bw": float(mag[k]),
            "peak_time_s": float(self.time_s[k]),
            "max_reserve_torque_Nm": float(np.abs(self.reserve_torques_Nm).max(initial=0.0)),
            "frames_with_reserves": int((np.abs(self.reserve_torques_Nm).max(axis=1) >= 1.0).sum()),
            "static_optimisation_converged": bool(self.static_optimisation_converged.all()),
            "max_pelvis_residual_force_N": _max_abs(
                self.pelvis_residuals, rotational=False, kinds=self.coordinate_is_rotational
            ),
            "max_pelvis_residual_moment_Nm": _max_abs(
                self.pelvis_residuals, rotational=True, kinds=self.coordinate_is_rotational
            ),
            "seat_off_s": [float(t) for t in self.seat_off_s],
            "peak_after_seat_off_bw": [p for _, p, _ in self.rise_peaks()],
        }

    def to_dict(self) -> dict:
        """JSON-compatible dictionary of every per-frame array and the run's metadata."""

        def arr(a: np.ndarray) -> list:
            return np.round(np.asarray(a, float), 6).tolist()

        return {
            "source": self.source,
            "side": self.side,
            "model": self.model.name,
            "mass_kg": self.mass_kg,
            "body_weight_N": self.body_weight_N,
            "cutoff_hz": self.cutoff_hz,
            "grf_source": self.grf_source,
            "static_optimisation_balance": self.balance,
            "static_optimisation_strengths": self.muscle_strengths,
            "muscle_geometry": self.muscle_geometry,
            "frame": "force on the femoral head, femur frame (docs/conventions.md); GRF in ground (Y up)",
            "summary": self.summary(),
            "notes": list(self.notes),
            "time_s": arr(self.time_s),
            "hip_flexion_deg": arr(self.hip_flexion_deg),
            "hip_adduction_deg": arr(self.hip_adduction_deg),
            "hip_rotation_deg": arr(self.hip_rotation_deg),
            "hip_force_on_head_femur_N": arr(self.hip_force_on_head_femur_N),
            "hip_moment_Nm": arr(self.hip_moment_Nm),
            "reserve_torques_Nm": arr(self.reserve_torques_Nm),
            "muscle_names": list(self.muscle_names),
            "muscle_forces_N": arr(self.muscle_forces_N),
            "grf_force_N": {k: arr(v) for k, v in self.grf_force_N.items()},
            "grf_cop_m": {k: arr(v) for k, v in self.grf_cop_m.items()},
            "support": None if self.support is None else self.support.astype(int).tolist(),
            "seat_off_s": list(self.seat_off_s),
            "phase": None if self.phase is None else self.phase.tolist(),
            "joint_torques": {k: arr(v) for k, v in self.joint_torques.items()},
            "pelvis_residuals": {k: arr(v) for k, v in self.pelvis_residuals.items()},
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text."""
        return json.dumps(self.to_dict())

    def mot_text(self) -> str:
        """OpenSim storage (``.mot``) of joint torques, hip force, reserves and GRFs."""
        columns: list[tuple[str, np.ndarray]] = []
        for c, tau in self.joint_torques.items():
            columns.append(
                (f"{c}_{'moment' if self.coordinate_is_rotational.get(c, True) else 'force'}", tau)
            )
        for k, axis in enumerate("xyz"):
            columns.append((f"hip_force_on_head_femur_{axis}", self.hip_force_on_head_femur_N[:, k]))
        for k, name in enumerate(("flexion", "adduction", "rotation")):
            columns.append((f"hip_{name}_reserve", self.reserve_torques_Nm[:, k]))
        for side, prefix in (("r", ""), ("l", "1_")):
            for k, axis in enumerate("xyz"):
                columns.append((f"{prefix}ground_force_v{axis}", self.grf_force_N[side][:, k]))
            for k, axis in enumerate("xyz"):
                columns.append((f"{prefix}ground_force_p{axis}", self.grf_cop_m[side][:, k]))
        buf = io.StringIO()
        buf.write(f"hip_inverse_dynamics\nversion=1\nnRows={self.n_frames}\nnColumns={len(columns) + 1}\n")
        buf.write("inDegrees=no\nendheader\n")
        buf.write("time\t" + "\t".join(name for name, _ in columns) + "\n")
        table = np.column_stack([self.time_s] + [v for _, v in columns])
        for row in table:
            buf.write("\t".join(f"{v:.8g}" for v in row) + "\n")
        return buf.getvalue()

    def osim_text(self) -> str:
        """The model used, as an OpenSim 4 ``.osim`` document."""
        return osim_xml_text(self.model)


def _max_abs(values: dict[str, np.ndarray], *, rotational: bool, kinds: dict[str, bool]) -> float:
    chosen = [np.abs(v).max(initial=0.0) for k, v in values.items() if kinds.get(k, True) == rotational]
    return float(max(chosen, default=0.0))
