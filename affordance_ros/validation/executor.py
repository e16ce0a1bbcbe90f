"""
The validation loop as a state machine, independent of ROS (Sec. VI-B).

Loop: choose the smallest primitive that is not validated yet; for grasps,
first plan its candidate poses not planned yet and report those the robot
cannot reach as one observation of disbelief (a reach check); choose the pose
x = argmax C_a(x) on it, plan with the robot model, run the experiment
(:mod:`.experiments`) through the :class:`Driver`, turn its outcome into a
selective observation, wait for the fused belief, repeat.

:class:`Executor` is driven by whoever owns it: the ``validation_executor``
node feeds it what the robot senses (``on_*`` methods) and calls
:meth:`Executor.tick` from a wall-clock timer; a test does the same with a
fake driver. Every decision is made here; the node only translates messages.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

from ..core.belief import BeliefGrid
from ..core.generalization import SelectiveObservation
from . import strategy
from .experiments import Aborted, Tolerances, Wait, prismatic_grasp, pull_handle, support_press
from .outcome import Outcome, observation_for
from .planning import NO_FIT, GraspPlanner, PressPlanner, obstacles_from_primitives

AFFORDANCES = ("g_prismatic", "support", "pull")
MODES = ("autonomous", "on_request")


class Driver(Protocol):
    """What the executor commands: the robot's driver interface and the evidence sink."""

    def now(self) -> float: ...  # the driver's clock (sim time), seconds
    def send_base(self, x: float, y: float, yaw: float) -> None: ...
    def send_trajectory(self, names, points) -> None: ...

    def send_observations(  # to the executor's affordance, or to ``affordance``
        self, observations: Sequence[SelectiveObservation], affordance: str | None = None
    ) -> None: ...


class Log(Protocol):
    def info(self, msg: str) -> None: ...
    def warning(self, msg: str) -> None: ...
    def error(self, msg: str) -> None: ...


@dataclass
class ExecutorConfig:
    """
    The executor's parameters.

    Their meaning: the node's PARAMS, nodes/validation_executor.py.
    """

    affordance: str = "g_prismatic"
    mode: str = "autonomous"
    max_uncertainty: float = 0.3
    max_attempts: int = 3
    candidates: str = "plausible"
    max_experiments: int = 0
    request_snap: float = 0.02
    eta: float = 0.8
    sigma_pos: float = 0.03
    sigma_rot: float = 0.1
    eta_unreachable: float = 0.8
    sigma_pos_unreachable: float = 0.01
    sigma_rot_unreachable: float = 0.1
    reach_check: bool = True
    reach_check_max: int = 64
    reach_check_budget: float = 0.25
    min_closure: float = 0.1
    heading: float = 0.0
    stance_clearance: float = 0.02
    edge_margin: float = -0.04
    min_load: float = 20.0
    pull_distance: float = 0.15
    pull_duration: float = 3.0
    pull_min_travel: float = 0.05
    sensor_timeout: float = 5.0
    belief_timeout: float = 20.0
    reset_jump: float = 0.1
    max_base_speed: float = 1.0
    abort_backoff: float = 20.0

    def __post_init__(self):
        if self.affordance not in AFFORDANCES:
            raise ValueError(f"affordance must be one of {AFFORDANCES}, not {self.affordance!r}")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, not {self.mode!r}")
        if self.candidates not in strategy.CANDIDATES:
            raise ValueError(
                f"candidates must be one of {strategy.CANDIDATES}, not {self.candidates!r}"
            )

    @classmethod
    def from_params(cls, params: Mapping) -> "ExecutorConfig":
        """
        Return the fields of ``params`` (a node's parameter dict) that the executor uses.

        others are ignored.
        """
        return cls(**{f.name: params[f.name] for f in fields(cls) if f.name in params})


@dataclass
class ReachCheck:
    """A running reach check: candidate poses of one primitive planned a few per tick."""

    primitive_id: int
    primitive: object
    rows: list[int]  # grid rows being planned
    positions: np.ndarray  # (n, 1, 3) their poses, copied (the grid may be replaced meanwhile)
    quaternions: np.ndarray  # (n, 1, 4)
    done: int = 0  # rows planned so far
    unreachable: list[int] = field(default_factory=list)  # indices into rows
    blocked: list[int] = field(default_factory=list)  # indices into rows: the arm's path blocked


@dataclass
class ReachMemory:
    """What reach checks found on one pose grid (a new grid, i.e. a new view, starts afresh)."""

    grid_size: int | None = None
    checked: dict[int, set] = field(default_factory=dict)  # primitive -> rows already planned
    unreachable: dict[int, set] = field(
        default_factory=dict
    )  # primitive -> rows found unreachable
    blocked: dict[int, set] = field(default_factory=dict)  # primitive -> rows, arm path blocked

    def for_grid(self, grid: BeliefGrid) -> "ReachMemory":
        if self.grid_size != len(grid):
            self.grid_size, self.checked, self.unreachable = len(grid), {}, {}
            self.blocked = {}
        return self


@dataclass
class Request:
    """A pilot's request to validate a pose (unit quaternion)."""

    position: np.ndarray
    quaternion: np.ndarray


@dataclass
class Backoff:
    """
    Poses whose experiment aborted, and primitives resting after an abort.

    After an abort the primitive is left alone for ``seconds`` (doubling with
    each further abort on it) while other primitives are tried; once it is
    visited again, the poses that aborted are tried last.
    """

    seconds: float
    until: dict[int, float] = field(default_factory=dict)  # primitive -> wall time it rests until
    streak: dict[int, int] = field(default_factory=dict)  # primitive -> aborts in a row
    rows: dict[int, set] = field(default_factory=dict)  # primitive -> grid rows that aborted

    def record(self, pid: int, row: int, now: float) -> float:
        n = self.streak[pid] = self.streak.get(pid, 0) + 1
        if row >= 0:
            self.rows.setdefault(pid, set()).add(int(row))
        wait = self.seconds * 2 ** (n - 1)
        self.until[pid] = now + wait
        return wait

    def succeeded(self, pid: int) -> None:
        self.streak.pop(pid, None)

    def resting(self, now: float) -> set[int]:
        return {pid for pid, t in self.until.items() if t > now}

    def forget_rows(self) -> None:  # a new pose grid: its rows mean other poses
        self.rows.clear()


@dataclass
class AwaitedUpdate:
    grid_count: int  # beliefs received when the observation went out
    since: float  # wall time it went out


class Executor:
    """The validation state machine; see the module docstring."""

    def __init__(
        self,
        config: ExecutorConfig,
        spec,
        log: Log,
        driver: Driver,
        *,
        arm: str = "right",
        leg: str = "left",
        press_depth: float = 0.05,
        tolerances: Tolerances | None = None,
        planner=None,
        wall: Callable[[], float] = time.monotonic,
    ):
        self.cfg = config
        self.spec = spec
        self.log = log
        self.driver = driver
        self.wall = wall
        if planner is not None:
            self.planner = planner
        elif config.affordance in ("g_prismatic", "pull"):
            self.planner = GraspPlanner(spec, arm)
        else:
            self.planner = PressPlanner(
                spec,
                leg,
                depth=press_depth,
                stance_clearance=config.stance_clearance,
                edge_margin=config.edge_margin,
            )
        self.tol = tolerances or Tolerances()
        # what the robot senses and knows
        self.grid: BeliefGrid | None = None
        self.grid_count = 0
        self.primitives: list = []
        self.obstacles: list = []  # floor footprints of the perceived furniture
        self.q: dict = {}
        self.effort: dict = {}
        self.q_wall: float | None = None
        self.base_xyyaw: tuple | None = None
        self.base_t = 0.0
        self.cloud_xyz, self.cloud_t = None, -1.0
        # the state machine
        self.state = "waiting for belief"
        self.paused = False
        self.finished = False
        self.experiment = None  # the running experiment generator
        self.wait: Wait | None = None
        self.wait_t0 = 0.0
        self.current: strategy.Target | None = None
        self.pending_request: Request | None = None
        self.triggered = 0
        self.attempts: dict[int, int] = {}
        self.count = 0
        self.last_outcome = "none"
        self.awaiting: AwaitedUpdate | None = None
        self.check: ReachCheck | None = None
        self.reach = ReachMemory()
        self.aborted = 0  # experiments aborted so far
        self.backoff = Backoff(config.abort_backoff)

    # -- the Robot interface of the experiments (validation/experiments.py) ----------------
    def now(self) -> float:
        return self.driver.now()

    def joints(self) -> dict:
        return dict(self.q)

    def efforts(self) -> dict:
        return dict(self.effort)

    def base(self) -> tuple:
        return self.base_xyyaw

    def cloud(self) -> tuple:
        return self.cloud_xyz, self.cloud_t

    def send_base(self, x, y, yaw):
        self.driver.send_base(x, y, yaw)

    def send_trajectory(self, names, points):
        self.driver.send_trajectory(names, points)

    # -- inputs ----------------------------------------------------------------------------
    def on_belief(self, grid: BeliefGrid) -> None:
        if self.grid is not None and len(grid) != len(self.grid):
            self.backoff.forget_rows()
        self.grid = grid
        self.grid_count += 1

    def on_primitives(self, primitives: list) -> None:
        self.primitives = list(primitives)
        if isinstance(self.planner, GraspPlanner):  # what reach checks plan around, once per scene
            self.obstacles = obstacles_from_primitives(self.primitives)

    def on_joints(
        self,
        names: Sequence[str],
        positions: Sequence[float],
        efforts: Sequence[float] | None = None,
    ) -> None:
        self.q.update(zip(names, positions))
        if efforts is not None:
            self.effort.update(zip(names, efforts))
        self.q_wall = self.wall()

    def on_base(self, x: float, y: float, yaw: float, stamp: float) -> None:
        if self.base_xyyaw is not None:
            # Faster than the base can drive between two stamps (messages may be skipped): a reset.
            moved = float(np.hypot(x - self.base_xyyaw[0], y - self.base_xyyaw[1]))
            if moved > self.cfg.reset_jump + self.cfg.max_base_speed * max(
                0.0, stamp - self.base_t
            ):
                self.abort("the base jumped (driver reset?)")
        self.base_xyyaw, self.base_t = (x, y, yaw), stamp

    def on_cloud(self, xyz: np.ndarray, stamp: float) -> None:
        self.cloud_xyz, self.cloud_t = xyz, stamp

    def on_request(self, position, quaternion) -> bool:
        """Queue a pilot request; False (and nothing queued) for a NaN or zero pose."""
        pos = np.asarray(position, dtype=np.float64).reshape(3)
        q = np.asarray(quaternion, dtype=np.float64).reshape(4)
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(q)) and np.linalg.norm(q) > 1e-6):
            self.log.warning("validation request with a NaN or zero pose ignored")
            return False
        self.pending_request = Request(pos, q / np.linalg.norm(q))
        self.log.info(f"pilot request: validate near ({pos[0]:.2f}, {pos[1]:.2f}, {pos[2]:.2f})")
        return True

    # -- commands (the node's services) -------------------------------------------------------
    def trigger(self) -> str:
        self.triggered += 1
        return f"next validation queued ({self.state})"

    def pause(self, paused: bool) -> str:
        self.paused = bool(paused)
        return "paused" if self.paused else "resumed"

    def stop(self) -> str:
        self.abort("stopped by request")
        if self.check is not None:
            self.reach.checked.get(self.check.primitive_id, set()).difference_update(
                self.check.rows
            )
            self.check, self.state = None, "idle"
        self.paused = True
        return "stopped; ~/pause false resumes"

    # -- the loop ------------------------------------------------------------------------------
    def abort(self, why: str) -> None:
        if self.experiment is None:
            return
        try:
            self.experiment.throw(Aborted(why))
        except (Aborted, StopIteration):
            pass
        cur = self.current
        self.aborted += 1
        wait = self.backoff.record(cur.primitive_id, cur.row, self.wall())
        self.log.warning(
            f"experiment on primitive {cur.primitive_id} aborted: {why}; no observation published;"
            f" trying other primitives for {wait:.0f} s"
        )
        self.experiment, self.wait, self.current = None, None, None
        self.last_outcome = f"aborted: {why}"
        self.state = "idle"

    def tick(self) -> None:
        if self.experiment is not None:
            self.step_experiment()
            return
        if self.check is not None:
            if not self.paused:
                self.step_check()
            return
        if self.awaiting is not None:
            if (
                self.grid_count > self.awaiting.grid_count
                or self.wall() - self.awaiting.since > self.cfg.belief_timeout
            ):
                if self.grid_count <= self.awaiting.grid_count:
                    self.log.warning("no updated belief arrived; continuing with the last one")
                self.awaiting = None
            return
        if self.paused or self.finished:
            return
        if self.grid is None or self.q_wall is None or self.base_xyyaw is None:
            self.state = "waiting for belief, joint states and base pose"
            return
        target = None
        if self.pending_request is not None:
            target = self.requested_target(self.pending_request)
            self.pending_request = None
        elif self.cfg.mode == "autonomous" or self.triggered > 0:
            if self.cfg.max_experiments and self.count >= self.cfg.max_experiments:
                self.finish(f"{self.count} experiments done (max_experiments)")
                return
            areas = {p.id: p.area for p in self.primitives}
            resting = self.backoff.resting(self.wall())
            target = strategy.next_target(
                self.grid,
                areas,
                self.cfg.max_uncertainty,
                self.attempts,
                self.cfg.max_attempts,
                skip=resting,
                candidates=self.cfg.candidates,
            )
            if (
                target is None
                and resting
                and strategy.next_target(
                    self.grid,
                    areas,
                    self.cfg.max_uncertainty,
                    self.attempts,
                    self.cfg.max_attempts,
                    candidates=self.cfg.candidates,
                )
                is not None
            ):
                self.state = (
                    f"backing off after aborted experiments (primitives {sorted(resting)})"
                )
                return
            if target is None:
                self.finish("every primitive is validated or out of attempts")
                return
            target = self.avoid_aborted_rows(target)
            if self.begin_check(target.primitive_id):
                return
            self.triggered = max(0, self.triggered - 1)
        if target is not None:
            self.start(target)

    def avoid_aborted_rows(self, target: strategy.Target) -> strategy.Target:
        """
        Return the best candidate pose on the target's primitive whose experiment has not aborted.

        Return the target itself when there is none.
        """
        bad = self.backoff.rows.get(target.primitive_id)
        if not bad or target.row not in bad:
            return target
        g = self.grid
        for r in strategy.ranked_candidates(g, target.primitive_id, self.cfg.candidates):
            if int(r) not in bad:
                r = int(r)
                return strategy.Target(
                    target.primitive_id,
                    r,
                    g.poses.positions[r].copy(),
                    g.poses.quaternions[r].copy(),
                    float(g.selection[r]),
                    target.max_uncertainty,
                )
        return target

    def requested_target(self, req: Request) -> strategy.Target | None:
        """
        Return the grid pose a pilot request snaps to.

        Return the requested pose itself when no grid pose is near.
        """
        g = self.grid
        row = strategy.pose_near(g, req.position, req.quaternion)
        if row is None:
            return None
        pid = int(g.poses.primitive_ids[row])
        away = float(np.linalg.norm(g.poses.positions[row, 0] - req.position))
        if away <= self.cfg.request_snap:
            return strategy.Target(
                pid,
                row,
                g.poses.positions[row].copy(),
                g.poses.quaternions[row].copy(),
                float(g.selection[row]),
                strategy.max_uncertainty(g, pid),
            )
        # the pilot's own pose, tried as asked; its outcome spreads to the grid nearby
        self.log.info(
            f"validating the requested pose itself ({100 * away:.1f} cm from the nearest grid"
            f" pose, on primitive {pid})"
        )
        return strategy.Target(
            pid,
            -1,
            req.position[None].copy(),
            req.quaternion[None].copy(),
            float("nan"),
            strategy.max_uncertainty(g, pid),
        )

    # -- reach checks: the robot's model says which believed grasps it can take at all ------------
    def begin_check(self, pid: int) -> bool:
        """
        Start a reach check of the candidate poses of ``pid`` not planned yet (g_prismatic only).

        The candidates are those an experiment may try (the plausible poses, or
        the best guesses: strategy.candidate_rows). The first visit checks the
        poses vision believes in; later visits only those that became
        candidates since (an a+ spreads belief to neighbouring poses). A new
        pose grid (a new view) starts afresh.
        """
        if not self.cfg.reach_check or self.cfg.affordance != "g_prismatic":
            return False
        memory = self.reach.for_grid(self.grid)
        done = memory.checked.setdefault(pid, set())
        rows = [
            int(r)
            for r in strategy.ranked_candidates(self.grid, pid, self.cfg.candidates)
            if int(r) not in done
        ]
        rows = rows[: max(0, self.cfg.reach_check_max - len(done))]
        prim = next((p for p in self.primitives if p.id == pid), None)
        if not rows or prim is None:
            return False
        done.update(rows)
        g = self.grid
        self.check = ReachCheck(
            pid, prim, rows, g.poses.positions[rows].copy(), g.poses.quaternions[rows].copy()
        )
        self.state = f"reach check of primitive {pid} ({len(rows)} candidate poses)"
        return True

    def step_check(self) -> None:
        c = self.check
        t0 = self.wall()
        n = len(c.rows)
        try:
            while c.done < n and self.wall() - t0 < self.cfg.reach_check_budget:
                i = c.done
                plan = self.planner.feasible(
                    c.positions[i, 0],
                    c.quaternions[i, 0],
                    c.primitive,
                    self.primitives,
                    self.q,
                    self.spec.home,
                    obstacles=self.obstacles,
                )
                if not plan.ok:  # a blocked path is no evidence: that pose is only tried last
                    (c.unreachable if plan.blocked_by is None else c.blocked).append(i)
                c.done += 1
        except Exception as exc:  # a planning failure must not kill the node
            self.log.error(
                f"reach check of primitive {c.primitive_id} failed, no observation: "
                f"{type(exc).__name__}: {exc}"
            )
            self.check, self.state = None, "idle"
            return
        if c.done < n:
            return
        self.check = None
        bad, pid = c.unreachable, c.primitive_id
        self.last_outcome = f"reach check: {len(bad)} of {n} candidate poses unreachable"
        blocked = (
            f", {len(c.blocked)} with the arm's path blocked (tried last, no evidence)"
            if c.blocked
            else ""
        )
        self.log.info(
            f"reach check of primitive {pid}: {len(bad)} of {n} candidate poses unreachable"
            f"{blocked}"
        )
        if c.blocked:
            self.backoff.rows.setdefault(pid, set()).update(c.rows[i] for i in c.blocked)
        unreachable = self.reach.unreachable.setdefault(pid, set())
        unreachable.update(c.rows[i] for i in bad)
        blocked_rows = self.reach.blocked.setdefault(pid, set())
        blocked_rows.update(c.rows[i] for i in c.blocked)
        capped = len(self.reach.checked.get(pid, ())) >= self.cfg.reach_check_max
        if len(bad) + len(c.blocked) == n and (
            capped
            or (unreachable | blocked_rows).issuperset(
                int(r) for r in strategy.candidate_rows(self.grid, pid, self.cfg.candidates)
            )
        ):  # nothing to try: no evidence for the blocked ones, only no experiment
            self.attempts[pid] = max(self.attempts.get(pid, 0), self.cfg.max_attempts)
            why = "reachable" if not c.blocked else "reachable with a free arm path"
            self.log.info(f"no candidate pose on primitive {pid} is {why}: nothing to try there")
        if not bad:
            self.state = "idle"
            return
        out = Outcome(False, "unreachable", float("nan"))
        obs = [
            observation_for(
                out,
                c.positions[i],
                c.quaternions[i],
                eta=self.cfg.eta_unreachable,
                sigma_pos=self.cfg.sigma_pos_unreachable,
                sigma_rot=self.cfg.sigma_rot_unreachable,
            )
            for i in bad
        ]
        self.send(obs)

    def finish(self, why: str) -> None:
        if not self.finished:
            self.log.info(f"validation finished: {why}")
        self.finished = True
        self.state = "finished"

    def _is_kind(self, prim, target: strategy.Target, kind: str, label: str) -> bool:
        """Tell whether the target's primitive is known and of ``kind``; else log and skip it."""
        if prim is not None and prim.kind == kind:
            return True
        self.log.warning(f"primitive {target.primitive_id} is not a known {label}; skipped")
        self.current = None
        return False

    def start(self, target: strategy.Target) -> None:
        prim = next((p for p in self.primitives if p.id == target.primitive_id), None)
        self.current = target
        self.attempts[target.primitive_id] = self.attempts.get(target.primitive_id, 0) + 1
        grasp_args = (
            self,
            self.planner,
            target,
            prim,
            self.primitives,
            self.spec.home,
            self.spec.grasp_threshold,
            self.tol,
            self.cfg.min_closure,
        )
        if self.cfg.affordance == "g_prismatic":
            self.experiment = prismatic_grasp(*grasp_args)
        elif self.cfg.affordance == "pull":
            if not self._is_kind(prim, target, "cylinder", "bar"):
                return
            self.experiment = pull_handle(
                *grasp_args,
                distance=self.cfg.pull_distance,
                duration=self.cfg.pull_duration,
                min_travel=self.cfg.pull_min_travel,
            )
        else:
            if not self._is_kind(prim, target, "plane", "plane"):
                return
            self.experiment = support_press(
                self,
                self.planner,
                target,
                prim,
                self.spec.home,
                self.cfg.heading,
                self.tol,
                primitives=self.primitives,
                min_load=self.cfg.min_load,
            )
        p = target.position[0]
        self.log.info(
            f"experiment {self.count + 1}: primitive {target.primitive_id} "
            f"(attempt {self.attempts[target.primitive_id]}), pose ({p[0]:.2f}, {p[1]:.2f}, "
            f"{p[2]:.2f}), C = {target.selection:.3f}"
        )
        self.state = "planning"
        self.step_experiment(first=True)

    def step_experiment(self, first: bool = False) -> None:
        """Advance the running experiment: check its wait, resume it when the wait holds."""
        try:
            if first:
                self.wait = next(self.experiment)
            else:
                if self.q_wall is None or self.wall() - self.q_wall > self.cfg.sensor_timeout:
                    raise Aborted("the driver does not answer (no /joint_states)")
                if not self.wait.done():
                    why = self.wait.failed() if self.wait.failed is not None else None
                    if why is None and self.now() - self.wait_t0 > self.wait.timeout:
                        why = self.wait.timed_out()
                    if why is not None:
                        raise Aborted(why)
                    return
                self.wait = self.experiment.send(None)
            self.wait_t0 = self.now()
            self.state = f"waiting: {self.wait.what}"
        except StopIteration as stop:
            self.complete(stop.value)
        except Aborted as exc:
            self.abort(str(exc))
        except Exception as exc:  # a planning failure must not kill the node
            self.log.error(f"experiment failed, no observation: {type(exc).__name__}: {exc}")
            self.experiment, self.wait, self.current = None, None, None
            self.state = "idle"

    def complete(self, outcome: Outcome) -> None:
        t = self.current
        self.experiment, self.wait, self.current = None, None, None
        self.count += 1
        self.backoff.succeeded(t.primitive_id)
        measured = "".join(
            f", {k} {v:.3f}" if isinstance(v, float) else f", {k}: {v}"
            for k, v in (outcome.details or {}).items()
            if isinstance(v, (float, str))
        )
        if self.cfg.affordance == "pull":
            self.complete_pull(t, outcome, measured)
            return
        if outcome.exists is None:  # no experiment happened (no contact, the ground it stands on)
            if outcome.reason == "stands_on_it":
                self.attempts[t.primitive_id] = max(
                    self.attempts.get(t.primitive_id, 0), self.cfg.max_attempts
                )
            self.last_outcome = outcome.reason
            self.log.info(
                f"experiment {self.count} (primitive {t.primitive_id}) ended without evidence: "
                f"{outcome.reason}{measured}"
            )
            self.state = "idle"
            return
        # An outcome of the hand on the primitive (held, closed on air, gave way) names the
        # primitive, so fusion may spread it along it; reachability is a matter of the arm, not of
        # the primitive's shape: Eq. 8.
        if (outcome.details or {}).get(
            "why"
        ) == NO_FIT:  # the same for every target on it: no more attempts
            self.attempts[t.primitive_id] = max(
                self.attempts.get(t.primitive_id, 0), self.cfg.max_attempts
            )
        if outcome.reason == "unreachable":
            eta, sp, sr = (
                self.cfg.eta_unreachable,
                self.cfg.sigma_pos_unreachable,
                self.cfg.sigma_rot_unreachable,
            )
            pid = -1
        else:
            eta, sp, sr = self.cfg.eta, self.cfg.sigma_pos, self.cfg.sigma_rot
            pid = int(t.primitive_id)
        where = (
            t.position if outcome.position is None else np.asarray([outcome.position], dtype=float)
        )
        obs = observation_for(
            outcome, where, t.quaternion, eta=eta, sigma_pos=sp, sigma_rot=sr, primitive_id=pid
        )
        self.last_outcome = f"{outcome.reason} ({outcome.value:.3f})"
        self.log.info(
            f"experiment {self.count} on primitive {t.primitive_id}: {outcome.reason} (value"
            f" {outcome.value:.3f}) -> observation b={obs.belief:g} d={obs.disbelief:g}"
            f" eta={eta:g}{measured}"
        )
        self.send([obs])

    def complete_pull(self, t: strategy.Target, outcome: Outcome, measured: str) -> None:
        """
        Turn a pull's outcome into observations: on pull, and the grasp's reading on g_prismatic.

        One experiment, two readings, each an observation of one affordance: the hand's closure
        before the pull (held: g_prismatic a+; closed on air: a-) and what the pull did (the
        camera's view of the front, else the hand's travel: pull a+ when the drawer came, a- when
        it stayed; none when the hand slipped or never held). Fusion gives each to exactly one
        affordance's selective evidence; the grasp's climbs to pull through pull's rule
        (g_prismatic AND movable) as any grasp does, and nothing flows down from pull to its
        operands: a pull that stayed does not say which operand failed. An unreachable pose is
        the grasp's reach check (g_prismatic a-, Eq. 8 without the primitive).
        """
        d = outcome.details or {}
        pid = int(t.primitive_id)
        on_primitive = dict(
            eta=self.cfg.eta,
            sigma_pos=self.cfg.sigma_pos,
            sigma_rot=self.cfg.sigma_rot,
            primitive_id=pid,
        )
        grasp = None
        if outcome.reason == "unreachable":
            grasp = observation_for(
                Outcome(False, "unreachable", float("nan")),
                t.position,
                t.quaternion,
                eta=self.cfg.eta_unreachable,
                sigma_pos=self.cfg.sigma_pos_unreachable,
                sigma_rot=self.cfg.sigma_rot_unreachable,
            )
        elif d.get("grasp_exists") is not None:
            grasp = observation_for(
                Outcome(bool(d["grasp_exists"]), str(d.get("grasp_reason", "")), float("nan")),
                t.position,
                t.quaternion,
                **on_primitive,
            )
        pulled = None
        if outcome.exists is not None and outcome.reason != "unreachable":
            pulled = observation_for(outcome, t.position, t.quaternion, **on_primitive)
        self.last_outcome = f"{outcome.reason} ({outcome.value:.3f})"
        said = [
            f"{name} b={o.belief:g} d={o.disbelief:g}"
            for name, o in (("pull", pulled), ("g_prismatic", grasp))
            if o is not None
        ]
        self.log.info(
            f"experiment {self.count} on primitive {pid}: pull {outcome.reason} (value"
            f" {outcome.value:.3f}) -> {'; '.join(said) or 'no observation'}{measured}"
        )
        if grasp is not None:
            self.driver.send_observations([grasp], affordance="g_prismatic")
        if pulled is not None:
            self.send([pulled])
        elif grasp is not None:  # the grasp's evidence reaches pull through its rule
            self.awaiting = AwaitedUpdate(self.grid_count, self.wall())
            self.state = "waiting for the fused belief"
        else:
            self.state = "idle"

    def send(self, observations: list[SelectiveObservation]) -> None:
        """Hand observations to the driver's evidence sink and wait for the fused belief."""
        self.driver.send_observations(observations)
        self.awaiting = AwaitedUpdate(self.grid_count, self.wall())
        self.state = "waiting for the fused belief"

    def status(self) -> dict[str, str]:
        """Return the key-value status: what /validation/status carries."""
        cur = self.current
        return {
            "state": self.state,
            "mode": self.cfg.mode,
            "paused": str(self.paused),
            "experiments": str(self.count),
            "aborted": str(self.aborted),
            "last_outcome": self.last_outcome,
            "primitive": str(cur.primitive_id) if cur else "",
            "pose": " ".join(f"{v:.3f}" for v in cur.position[0]) if cur else "",
        }
