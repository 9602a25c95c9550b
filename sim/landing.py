"""Perching: pads that catch on the ceiling within limits, and the outcome of a landing.

Each pad has an inactive ``connect`` (ball) equality to the world (sim/model.py).  A pad
touching the ceiling catches when it presses with at least the catch force and slides at
no more than the catch slip (sim.physics; the idealised physics catches on any touch);
its equality is then switched on, anchored at the pad's world point pinned flush with the
ceiling, not where it penetrated (docs/MODEL.md, "Landing").  A pad that skids stays
free and may catch on a later step.  A caught pad whose equality pulls with more than the
hold force lets go.  For ``connect``, eq_data[0:3] is the anchor in body1's frame (the
drone, or the pad's leg) and eq_data[3:6] the point in the world.

Outcome: the pads attached at the end (0-4), rotor and body strikes, and the verdict:
``crash`` for a rotor or body strike before the pads hold (the last caught pad's catch,
or any strike when fewer than two pads hold), else four-leg (>= 3 pads, the original's
rule), two-leg (2 pads), or failed.  The idealised physics keeps the original's verdicts,
in which a strike still counts as a landing.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import mujoco
import numpy as np

from sim import params as P
from sim.physics import Physics

VERDICTS = ("four-leg", "two-leg", "crash", "failed")
HOLD_FILTER_S = 0.005  # the pads' equality time constant (sim.params.EQUALITY_SOLREF)
CLEAN_VERDICTS = ("four-leg", "two-leg")


@dataclass
class Outcome:
    """What became of a landing (sim.landing's module docstring gives the verdicts)."""

    pads_attached: int = 0
    body_contact: bool = False
    rotor_contact: bool = False
    first_contact_s: float = math.nan
    impact_speed_m_s: float = math.nan
    impact_pitch_deg: float = math.nan
    pad_times_s: list[float] = field(default_factory=list)
    catch_slips_m_s: list[float] = field(default_factory=list)  # each catch's slide along the ceiling (NaN: unread)
    strike_s: float = math.nan  # the first rotor or body contact
    hold_s: float = math.nan  # the catch of the last pad that still holds at the end
    skids: int = 0  # steps on which a touching pad did not catch
    releases: int = 0  # caught pads that let go
    max_touch_n: float = 0.0  # the largest normal force on a touching, free pad
    max_pull_n: float = 0.0  # the largest low-passed pull on a caught pad
    crash_rule: bool = True

    @property
    def struck_before_hold(self) -> bool:
        """A rotor or body strike before the pads held (any strike, when fewer than 2 hold)."""
        if math.isnan(self.strike_s):
            return False
        return self.pads_attached < 2 or math.isnan(self.hold_s) or self.strike_s < self.hold_s

    @property
    def verdict(self) -> str:
        """crash, four-leg, two-leg or failed."""
        if self.crash_rule and self.struck_before_hold:
            return "crash"
        if self.pads_attached >= 3:
            return "four-leg"
        if self.pads_attached == 2:
            return "two-leg"
        return "failed"

    def as_dict(self) -> dict:
        """The fields and the verdict, as plain data."""
        return {**asdict(self), "verdict": self.verdict}

    def copy(self) -> "Outcome":
        """A copy whose lists are its own (copy.deepcopy, ten times faster: saved every frame)."""
        return replace(self, pad_times_s=list(self.pad_times_s), catch_slips_m_s=list(self.catch_slips_m_s))


@dataclass(frozen=True)
class PerchingState:
    """What Perching.save() keeps for restore(): which pads are caught, when each caught
    [s], each caught pad's low-passed pull [N], the outcome so far, and the pads'
    equality data (their anchors)."""

    stuck: tuple[bool, ...]
    catch_times: tuple[float, ...]
    pull_n: tuple[float, ...]
    outcome: Outcome
    eq_data: np.ndarray


class Perching:
    """Watches contacts each step, catches and releases pads, and keeps the outcome."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, ceiling_m: float,
                 physics: Physics = Physics.idealised()) -> None:
        self.model, self.data, self.ceiling_m, self.physics = model, data, ceiling_m, physics
        self.limited = physics.pads_limited  # read at every step: a plain attribute
        self.ceiling = model.geom("ceiling").id
        self.pads = [model.geom(f"pad{i}").id for i in range(4)]
        self.pad_index = {pad: i for i, pad in enumerate(self.pads)}
        self.strikers = {model.geom(f"rotor{i}").id for i in range(4)} | {model.geom("body").id}
        self.rotors = {model.geom(f"rotor{i}").id for i in range(4)}
        self.body_geom = model.geom("body").id
        self.equalities = [model.equality(f"stick{i}").id for i in range(4)]
        self.pad_bodies = [int(model.geom_bodyid[pad]) for pad in self.pads]
        self.anchors = [np.array(model.eq_data[eq, 0:3]) for eq in self.equalities]
        self.stuck = [False] * 4
        self.catch_times = [math.nan] * 4
        self.pull_n = [0.0] * 4  # each caught pad's low-passed pull [N]
        self.outcome = Outcome(crash_rule=physics.crash)
        self.force = np.zeros(6)
        self.velocity = np.zeros(6)
        self.slip = math.nan  # the last pad's slide along the ceiling, as catches() read it [m/s]
        for eq in self.equalities:
            data.eq_active[eq] = 0

    def touching(self) -> dict[int, int]:
        """Geoms in contact with the ceiling this step, each with one of its contacts' index."""
        out = {}
        for k in range(self.data.ncon):
            contact = self.data.contact[k]
            if contact.geom1 == self.ceiling:
                out.setdefault(int(contact.geom2), k)
            elif contact.geom2 == self.ceiling:
                out.setdefault(int(contact.geom1), k)
        return out

    def update(self, t_s: float) -> bool:
        """Catch and release pads; True on the step of the first contact of any kind."""
        touched = self.touching() if self.data.ncon else {}
        if self.limited and any(self.stuck):
            self.release_overloaded()
        if not touched:
            return False
        first = math.isnan(self.outcome.first_contact_s)
        if first:
            self.outcome.first_contact_s = t_s
            self.outcome.impact_speed_m_s = float(np.linalg.norm(self.data.qvel[:3]))
            rotation = self.data.xmat[self.model.body("cf").id].reshape(3, 3)
            self.outcome.impact_pitch_deg = float(math.degrees(math.acos(max(-1.0, min(1.0, rotation[2, 2])))))
        if self.strikers.intersection(touched):
            self.outcome.body_contact |= self.body_geom in touched
            self.outcome.rotor_contact |= bool(self.rotors.intersection(touched))
            if math.isnan(self.outcome.strike_s):
                self.outcome.strike_s = t_s
        for pad, k in touched.items():
            i = self.pad_index.get(pad)
            if i is not None and not self.stuck[i]:
                if self.catches(i, k):
                    self.stick(i, t_s)
                else:
                    self.outcome.skids += 1
        self.settle_count()
        return first

    def catches(self, i: int, contact: int) -> bool:
        """Whether pad i, touching through ``contact``, catches on this step."""
        self.slip = math.nan
        if not self.limited:
            return True
        mujoco.mj_contactForce(self.model, self.data, contact, self.force)
        normal = abs(float(self.force[0]))
        self.outcome.max_touch_n = max(self.outcome.max_touch_n, normal)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_GEOM, self.pads[i], self.velocity, 0)
        self.slip = math.hypot(float(self.velocity[3]), float(self.velocity[4]))  # along the ceiling (world x, y)
        return normal >= self.physics.catch_min_n and self.slip <= self.physics.catch_max_slip_m_s

    def release_overloaded(self) -> None:
        """Let go of caught pads pulled harder than the hold force.  The pull is the pad's
        load away from the ceiling and along it (its push into the ceiling does not count),
        low-passed over the catch's own time constant, HOLD_FILTER_S: the solver arrests a
        caught pad's rebound within a step or two, an impulse a real catch spreads over its
        engagement."""
        data, outcome = self.data, self.outcome
        gain = P.TIMESTEP_S / HOLD_FILTER_S
        # MuJoCo puts the equality rows first in the constraint arrays, ne of them (mjData.ne)
        # (it runs at every step while a pad is caught: the lists are read once, and a
        # connect's three rows, world x, y, z, are found by the list's own search: MuJoCo
        # makes an equality's rows one after another)
        ne = data.ne
        ids, forces = data.efc_id[:ne].tolist(), data.efc_force[:ne].tolist()
        released = False
        for i, eq in enumerate(self.equalities):
            if not self.stuck[i]:
                continue
            if ids.count(eq) == 3:
                k = ids.index(eq)
                fx, fy, fz = forces[k:k + 3]
            else:
                fx = fy = fz = 0.0
            pull = math.sqrt(fx * fx + fy * fy + max(fz, 0.0) ** 2)  # efc z > 0: the pad holds the vehicle up
            self.pull_n[i] += (pull - self.pull_n[i]) * gain
            outcome.max_pull_n = max(outcome.max_pull_n, self.pull_n[i])
            if self.pull_n[i] > self.physics.hold_max_n:
                data.eq_active[eq] = 0
                self.stuck[i] = False
                self.catch_times[i] = math.nan
                outcome.releases += 1
                released = True
        if released:  # else the count stands
            self.settle_count()

    def settle_count(self) -> None:
        """The pads attached now, and when the last of them caught."""
        self.outcome.pads_attached = sum(self.stuck)
        held = [t for t, s in zip(self.catch_times, self.stuck) if s]
        self.outcome.hold_s = max(held) if held else math.nan

    def save(self) -> PerchingState:
        """What update() changes: restore() puts it back (sim.flight steps ahead with it)."""
        return PerchingState(tuple(self.stuck), tuple(self.catch_times), tuple(self.pull_n), self.outcome.copy(),
                             self.model.eq_data[self.equalities].copy())

    def restore(self, saved: PerchingState) -> None:
        """Put back what save() kept."""
        self.stuck, self.catch_times, self.pull_n = list(saved.stuck), list(saved.catch_times), list(saved.pull_n)
        vars(self.outcome).update(vars(saved.outcome.copy()))  # in place: the flight's result holds it
        self.model.eq_data[self.equalities] = saved.eq_data

    def stick(self, i: int, t_s: float) -> None:
        """Catch pad i: switch its equality on, anchored flush with the ceiling."""
        eq = self.equalities[i]
        anchor = self.anchors[i]
        body = self.pad_bodies[i]
        rotation = self.data.xmat[body].reshape(3, 3)
        world = self.data.xpos[body] + rotation @ anchor
        world[2] = self.ceiling_m - P.PAD_RADIUS_M  # flush: the pad's centre one radius below the ceiling
        self.model.eq_data[eq, 0:3] = anchor
        self.model.eq_data[eq, 3:6] = world
        self.data.eq_active[eq] = 1
        self.stuck[i] = True
        self.catch_times[i] = t_s
        self.pull_n[i] = 0.0
        self.outcome.pad_times_s.append(t_s)
        self.outcome.catch_slips_m_s.append(self.slip)
