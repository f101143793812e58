"""Actuators and contact: muscle torque generators (eq. 4.1) and the buttocks-chair contact
(eqs. 4.6-4.7). All functions accept numbers or CasADi symbols.

Muscle torque generators (MTGs; Millard et al. 2019, thesis eq. 4.1) come in agonist/antagonist
pairs, one pair per joint other than the hip:

    tau = tau0 * (a * tau_A(theta) * tau_V(omega) + tau_P(theta))

with a Gaussian active-torque-angle curve, a De Groote et al. (2016) force-velocity curve on the
normalised shortening speed omega / omega_max, and an exponential passive curve that only engages
beyond the joint's comfortable range. The peak torques are both-sides values of the order of the
dynamometry that Millard's curves were fitted to (Anderson et al. 2007) scaled by body mass; the
curve parameters are smooth surrogates of Millard's Bezier curves (same peak, width, slope).
Not Anderson's totals as such: their Table 3 (55-65 years, male/female mean, both legs, 2 c1 m g H)
gives 4.9 (knee extension), 2.4 (knee flexion), 3.6 (plantarflexion) and 0.9 N m/kg (dorsiflexion)
at 1.75 m, but dynamometry measures every muscle crossing the joint, and here the biarticular
ones (rectus femoris, the hamstrings, gracilis, sartorius) are Hill-type hip units already, so the
knee MTGs stand for the rest (what Anderson's totals in the MTGs did: docs/validation.md,
"Predictive problems").
Activations are the controls, as in the thesis (no activation dynamics): this keeps the state at
12 and the problem small, and the effort term ||a||^2 of J1/J2 is defined on them directly. An
experiment (``ActivationDynamics``, off by default; not in the thesis) makes them states that follow
an excitation with first-order dynamics (De Groote et al. 2016).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import casadi as ca

# De Groote et al. (2016) force-velocity constants; v is the normalised lengthening speed (-1..1)
_FV_D1, _FV_D2, _FV_D3, _FV_D4 = -0.318, -8.149, -0.374, 0.886


def force_velocity(lengthening_speed_norm):
    """De Groote (2016) f_v; 1 at zero speed, 0 at the maximum shortening speed (-1)."""
    x = _FV_D2 * lengthening_speed_norm + _FV_D3
    return _FV_D1 * ca.log(x + ca.sqrt(x * x + 1.0)) + _FV_D4


@dataclass(frozen=True)
class TorqueGenerator:
    """One MTG (one direction of one joint), both sides lumped.

    The passive curve belongs to the MTG's own muscles: a flexor is stretched, and pushes towards
    flexion, when the joint extends past the flexor's ``passive_onset_rad`` (the lower limit of the
    comfortable range); an extensor beyond the upper limit.

    ``direction`` +1 produces flexion (positive joint) torque, -1 extension.
    ``peak_torque_Nm_per_kg`` tau0 per body mass; ``optimal_angle_rad`` and ``width_rad`` shape the
    active curve; ``max_speed_rad_s`` the force-velocity curve; the passive torque (which pushes
    in ``direction``) rises exponentially once the joint passes ``passive_onset_rad`` away from
    the direction of this MTG (a stretched agonist).
    """

    joint: str
    direction: int
    peak_torque_Nm_per_kg: float
    optimal_angle_rad: float
    width_rad: float
    max_speed_rad_s: float
    passive_onset_rad: float
    passive_scale_rad: float = math.radians(10.0)
    passive_fraction: float = 0.05

    def torque_Nm(self, activation, angle_rad, speed_rad_s, body_mass_kg: float, strength: float):
        tau0 = self.peak_torque_Nm_per_kg * body_mass_kg * strength
        active_angle = ca.exp(-(((angle_rad - self.optimal_angle_rad) / self.width_rad) ** 2))
        # the MTG shortens when the joint moves in its direction
        lengthening = -self.direction * speed_rad_s / self.max_speed_rad_s
        active_speed = force_velocity(lengthening)
        stretch = -self.direction * (angle_rad - self.passive_onset_rad) / self.passive_scale_rad
        passive = self.passive_fraction * ca.log(1.0 + ca.exp(stretch)) ** 2
        return self.direction * tau0 * (activation * active_angle * active_speed + passive)


@dataclass(frozen=True)
class ActivationDynamics:
    """First-order activation dynamics of De Groote et al. (2016, Ann Biomed Eng 44:2922, eq. 1 without
    its tanh smoothing; the form of Raasch et al. 1997 and Thelen 2003), excitation e in [0, 1]:

        da/dt = (e - a) / (tau_act (0.5 + 1.5 a))     for e >= a,
        da/dt = (e - a) (0.5 + 1.5 a) / tau_deact     for e < a.

    Not in the thesis (its activations are controls). The rate is monotone in e, so with e as a free
    control in [0, 1] the reachable rates at activation a are exactly
    [``rate_1_s(0, a)``, ``rate_1_s(1, a)``]: the transcription takes the rate as the variable and
    bounds it so (``rate_bounds_1_s``), which is the same dynamics without an excitation variable.
    The time constants are OpenSim's ``DeGrooteFregly2016Muscle`` defaults (15 and 60 ms).
    """

    activation_time_constant_s: float = 0.015
    deactivation_time_constant_s: float = 0.060

    def __post_init__(self) -> None:
        if not (self.activation_time_constant_s > 0.0 and self.deactivation_time_constant_s > 0.0):
            raise ValueError(f"activation dynamics: time constants {self.activation_time_constant_s}, "
                             f"{self.deactivation_time_constant_s} s must be > 0")

    def rate_1_s(self, excitation, activation):
        """da/dt (1/s) for excitation e and activation a (numbers or CasADi symbols)."""
        gain = 0.5 + 1.5 * activation
        rising = (excitation - activation) / (self.activation_time_constant_s * gain)
        falling = (excitation - activation) * gain / self.deactivation_time_constant_s
        return ca.if_else(excitation >= activation, rising, falling) if isinstance(
            excitation - activation, (ca.SX, ca.MX)) else (rising if excitation >= activation else falling)

    def rate_bounds_1_s(self, activation):
        """(slowest, fastest) da/dt at activation a: the rates with e = 0 and e = 1."""
        gain = 0.5 + 1.5 * activation
        return (-activation * gain / self.deactivation_time_constant_s,
                (1.0 - activation) / (self.activation_time_constant_s * gain))

    def excitation_margins(self, activation, rate_1_s):
        """(a from below, from above): both >= 0 iff ``rate_1_s`` is reachable at ``activation`` with an
        excitation in [0, 1]. They are the bounds of ``rate_bounds_1_s`` multiplied out (polynomial in
        a, for the NLP): a (0.5 + 1.5 a) + tau_deact da/dt >= 0 and 1 - a - tau_act (0.5 + 1.5 a) da/dt >= 0."""
        gain = 0.5 + 1.5 * activation
        return (activation * gain + self.deactivation_time_constant_s * rate_1_s,
                1.0 - activation - self.activation_time_constant_s * gain * rate_1_s)

    @property
    def rate_limits_1_s(self) -> tuple[float, float]:
        """Bounds of da/dt over every a in [0, 1] (box bounds of the rate variable)."""
        return -2.0 / self.deactivation_time_constant_s, 2.0 / self.activation_time_constant_s


def _deg(x: float) -> float:
    return math.radians(x)


#: MTG pairs (flexor, extensor) at every joint; the hip pair is used only if the Hill-type hip
#: muscles are switched off (e.g. for the model-only tests)
TORQUE_GENERATORS: tuple[TorqueGenerator, ...] = (
    # ankle: dorsiflexors weak, plantarflexors strong; range -30..40 deg
    TorqueGenerator("ankle", +1, 1.2, _deg(-5), _deg(45), _deg(400), _deg(-35)),
    TorqueGenerator("ankle", -1, 4.0, _deg(10), _deg(50), _deg(400), _deg(45)),
    # knee: extensors (quadriceps) peak near 60 deg flexion; range -5..140 deg
    TorqueGenerator("knee", +1, 3.0, _deg(40), _deg(70), _deg(600), _deg(-5)),
    TorqueGenerator("knee", -1, 8.0, _deg(70), _deg(80), _deg(600), _deg(145)),
    # hip (fallback only)
    TorqueGenerator("hip", +1, 2.4, _deg(40), _deg(80), _deg(600), _deg(-25)),
    TorqueGenerator("hip", -1, 3.6, _deg(70), _deg(80), _deg(600), _deg(135)),
    # lumbar: back extensors dominate
    TorqueGenerator("lumbar", +1, 2.0, _deg(0), _deg(60), _deg(300), _deg(-25)),
    TorqueGenerator("lumbar", -1, 3.6, _deg(30), _deg(60), _deg(300), _deg(25)),
    # shoulder and elbow: arms, both sides
    TorqueGenerator("shoulder", +1, 1.2, _deg(30), _deg(90), _deg(700), _deg(-60)),
    TorqueGenerator("shoulder", -1, 1.2, _deg(30), _deg(90), _deg(700), _deg(180)),
    TorqueGenerator("elbow", +1, 1.0, _deg(80), _deg(80), _deg(900), _deg(-5)),
    TorqueGenerator("elbow", -1, 0.8, _deg(70), _deg(80), _deg(900), _deg(150)),
)


# --- buttocks-chair contact, eqs. 4.6-4.7 -----------------------------------------------------------
@dataclass(frozen=True)
class ButtockContact:
    """Mooney-Rivlin buttocks model of the thesis (eqs. 4.6-4.7), normal direction only.

    The printed eq. 4.6 gives the elastic term with the sign of a tension; the force pushing the
    buttocks up is its negative, so that it opposes compression as the damping term does.
    """

    eta1_N: float = 213.0
    eta2_N: float = 34.0
    damping_N_s_m: float = 371.0
    transition_strain: float = 0.01
    smoothing_strain: float = 0.002  # softplus width replacing the kink at delta = 0

    def for_body_mass(self, mass_kg: float) -> ButtockContact:
        """The contact scaled to a patient: eta1, eta2 and c times mass / CONTACT_REFERENCE_MASS_KG.

        The thesis's constants are for one subject; as force constants they stand for a material
        times a contact area, and a heavier patient sits on a larger area. Unscaled, 80 % of the
        weight of a 120 kg patient would compress the tissue to 77 %, next to the pole of eq. 4.6
        (delta -> 1); scaled, every patient sits at the strain of the reference subject.
        """
        k = mass_kg / CONTACT_REFERENCE_MASS_KG
        return replace(self, eta1_N=k * self.eta1_N, eta2_N=k * self.eta2_N,
                       damping_N_s_m=k * self.damping_N_s_m)

    def strain(self, tissue_thickness_m, reference_thickness_m: float):
        """delta = (L - l) / L (eq. 4.7)."""
        return (reference_thickness_m - tissue_thickness_m) / reference_thickness_m

    def normal_force_N(self, delta, delta_rate_1_s, reference_thickness_m: float):
        """Upward force on the buttocks (N) for strain delta and its rate (eq. 4.6)."""
        w = self.smoothing_strain
        compressed = w * ca.log(1.0 + ca.exp(delta / w))  # smooth max(delta, 0)
        # a far-off iterate may push the tissue through the seat (delta >= 1, a pole of eq. 4.6):
        # a smooth ceiling at MAX_STRAIN keeps the force finite there
        compressed = compressed - w * ca.log(1.0 + ca.exp((compressed - MAX_STRAIN) / w))
        stretch = 1.0 - compressed
        elastic = (self.eta1_N * stretch - self.eta2_N) * (1.0 / stretch**3 - 1.0)
        damping = (self.damping_N_s_m * reference_thickness_m * delta_rate_1_s
                   * ca.tanh((compressed / self.transition_strain) ** 2))
        return elastic + damping

    def strain_for_force(self, force_N: float) -> float:
        """Static strain at which the elastic term carries ``force_N`` (bisection)."""
        lo, hi = 0.0, 0.79
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            stretch = 1.0 - mid
            f = (self.eta1_N * stretch - self.eta2_N) * (1.0 / stretch**3 - 1.0)
            lo, hi = (mid, hi) if f < force_N else (lo, mid)
        return 0.5 * (lo + hi)


MAX_STRAIN = 0.85
#: body mass of the subject the thesis's contact constants are taken to describe (the reference body)
CONTACT_REFERENCE_MASS_KG = 75.0
BUTTOCK_CONTACT = ButtockContact()
