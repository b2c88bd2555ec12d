"""The airship learner: the longitudinal and lateral units, their training and their file.

A learner folder holds ``learner.json`` (format, version, parameters, actuator
limits, info) and one LWRQ learner file per unit (:mod:`learner.persistence`).
Version 3 files describe each unit completely (a ``neighbour`` unit's file
says so and holds its NeighbourParams); version 2 ones are still read.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from learner.airship.controller import AirshipController, Exploration
from learner.airship.features import (
    LONGITUDINAL_STATES,
    UNITS,
    FloatArray,
    lateral_state,
    longitudinal_state,
)
from learner.airship.params import AirshipLearnerParams, UnitParams, actuator_limits
from learner.airship.replay import Progress, action_replay
from learner.airship.transitions import Demonstration, Transitions, demonstration_transitions
from learner.airship.tuning import choose_h, choose_weights
from learner.airship.units import load_unit, make_unit
from learner.airship.values import return_to_go
from learner.lwrq import LWRQ

FORMAT = "airship-studio-airship-learner"
#: 2: the longitudinal ``turn`` state; 3: unit files describe their unit (selector, NeighbourParams)
FORMAT_VERSION = 3
#: the versions :meth:`AirshipLearner.load` reads
READABLE_VERSIONS = (2, 3)
#: the longitudinal state's heave, w and Δz (:meth:`AirshipLearner.longitudinal_query`)
_HEAVE = (LONGITUDINAL_STATES.index("w"), LONGITUDINAL_STATES.index("dz"))


class AirshipLearner:
    """The longitudinal and lateral units together, with their parameters and history.

    ``info`` records what the learner was made from: recordings, dataset
    sizes, replay convergence curves, the automatic parameter choice.
    """

    def __init__(
        self,
        params: AirshipLearnerParams | None = None,
        sim_params: Any = None,
        info: dict[str, Any] | None = None,
    ) -> None:
        self.params = params or AirshipLearnerParams()
        self.limits = actuator_limits(sim_params)
        self.units: dict[str, LWRQ] = self._empty_units()
        self.info: dict[str, Any] = dict(info or {})

    def _empty_units(self) -> dict[str, LWRQ]:
        return {name: make_unit(name, getattr(self.params, name), self.limits) for name in UNITS}

    @property
    def longitudinal(self) -> LWRQ:
        return self.units["longitudinal"]

    @property
    def lateral(self) -> LWRQ:
        return self.units["lateral"]

    def dataset_sizes(self) -> dict[str, int]:
        """Entries of each unit's dataset."""
        return {name: len(unit) for name, unit in self.units.items()}

    def transitions(self, demos: Sequence[Demonstration]) -> dict[str, list[Transitions]]:
        """Each unit's transitions of each demonstration, at the decision period."""
        out: dict[str, list[Transitions]] = {"longitudinal": [], "lateral": []}
        for demo in demos:
            lon, lat = demonstration_transitions(
                demo, self.params.decision_period_s, self.params.hold_s
            )
            out["longitudinal"].append(lon)
            out["lateral"].append(lat)
        return out

    def train(self, demos: Sequence[Demonstration], progress: Progress | None = None) -> None:
        """The pilot-demonstration stage (Ch. 6.1): every demonstration's transitions
        into both units, valued by their returns-to-go (``values`` ``return-to-go``,
        :func:`learner.airship.values.return_to_go`) or by action replay
        (``q-learning``, :func:`action_replay`)."""
        if not demos:
            raise ValueError("training needs at least one demonstration")
        per_unit = self.transitions(demos)
        left_out = self.outvalued(demos, per_unit)
        if left_out:
            self.info["left_out"] = [report for _, report in left_out]
            keep = sorted(set(range(len(demos))) - {i for i, _ in left_out})
            demos = [demos[i] for i in keep]
            per_unit = {n: [trs[i] for i in keep] for n, trs in per_unit.items()}
        if self.params.auto:
            self._choose_params(per_unit, progress)
        self.info.setdefault("demonstrations", []).extend(d.name for d in demos)
        self.info["transitions"] = {n: int(sum(len(t) for t in trs)) for n, trs in per_unit.items()}
        if self.params.values == "return-to-go":
            # progress: in proportion to the transitions added (the work of adding them)
            total, done = max(sum(self.info["transitions"].values()), 1), 0
            for name, trs in per_unit.items():
                for tr in trs:
                    self.add_transitions(name, tr.s, tr.a, tr.R)
                    done += len(tr)
                    if progress is not None:
                        progress(done / total, f"{name}: {done} of {total} transitions")
        else:
            self.info["replay_change"] = self._replay(per_unit, progress)
        self.info["dataset_sizes"] = self.dataset_sizes()
        if progress is not None:
            progress(1.0, "trained")

    def outvalued(
        self, demos: Sequence[Demonstration], per_unit: dict[str, list[Transitions]]
    ) -> list[tuple[int, dict[str, Any]]]:
        """The demonstrations their values leave out, as (index, report).

        A demonstration's start value is V_0 = Σ_units G_0, its units' returns-to-go
        (:func:`learner.airship.values.return_to_go`) at its first decision: what
        the flight earned from its start state on. Demonstrations of one task
        (``Demonstration.task``) that start at one state (the units' states equal
        to 1e-3) are flown from the same place to the same box, so their V_0
        compare the pilots: one with V_0 < V_best − ``demo_tolerance`` · |V_best|
        is left out (a late or noisy pilot's actions would be the nearest stored
        ones along much of the course, however their values compare). Flights
        with no task, or the only one of their task and start, are kept.
        """
        groups: dict[tuple[str, bytes], list[tuple[int, float]]] = {}
        for i, demo in enumerate(demos):
            trs = [per_unit[name][i] for name in UNITS]
            if demo.task is None or not all(len(tr) for tr in trs):
                continue
            start = np.round(np.concatenate([tr.s[0] for tr in trs]), 3) + 0.0
            v0 = sum(
                float(return_to_go(tr.R, self.units[name].gamma)[0])
                for name, tr in zip(UNITS, trs, strict=True)
            )
            groups.setdefault((demo.task, start.tobytes()), []).append((i, v0))
        out: list[tuple[int, dict[str, Any]]] = []
        for (task, _), members in groups.items():
            best = max(v for _, v in members)
            floor = best - self.params.demo_tolerance * abs(best)
            out.extend(
                (i, {"name": demos[i].name, "task": task, "start_value": v, "best_value": best})
                for i, v in members
                if v < floor
            )
        return sorted(out, key=lambda item: item[0])

    def add_transitions(
        self, unit: str, s: FloatArray, a: FloatArray, R: FloatArray, sparsify: bool = True
    ) -> None:
        """One flight's decisions (states, applied actions, period rewards, in time
        order) into ``unit``, each valued by its return-to-go. With ``sparsify``
        (Sec. 3.1), a pair that visits a stored one overwrites that one's value;
        without, every pair is stored as flown (a practice flight: the pairs are
        the course the learner must fly again, and a visited pair would keep its
        old action) and supersedes the stored pairs at exactly its state (they
        are removed): at such a state the nearest-state choice would otherwise
        weigh the new pair against the old ones by value, and an old pair's
        value, learned on a course flown before, can beat the new one there and
        lead the learner off the course it must fly again. The oldest entries
        make room beyond the capacity."""
        if not len(R):
            return
        target = self.units[unit]
        values = return_to_go(R, target.gamma)
        if sparsify:
            target.add(s, a, values)
            return
        s = np.asarray(s, float) + 0.0  # + 0.0: -0.0 and 0.0 are one state
        new_states = {row.tobytes() for row in s}
        stored = target.states + 0.0
        stale = np.array([row.tobytes() in new_states for row in stored], dtype=bool)
        if stale.any():
            kept = make_unit(unit, getattr(self.params, unit), self.limits)
            kept.lwr.append(target.lwr.features[~stale], target.lwr.labels[~stale])
            self.units[unit] = target = kept
        pairs = np.concatenate([s, np.asarray(a, float)], axis=1)
        overflow = len(target) + len(pairs) - target.capacity
        if overflow > 0:
            target.lwr.drop_oldest(overflow)
        target.lwr.append(pairs[-target.capacity :], values[-target.capacity :])

    def copy(self) -> AirshipLearner:
        """An independent learner with the same parameters, limits, info and data."""
        twin = AirshipLearner(self.params, info=json.loads(json.dumps(self.info)))
        twin.limits = dict(self.limits)
        twin.units = twin._empty_units()
        for name, unit in self.units.items():
            twin.units[name].lwr.append(unit.lwr.features, unit.lwr.labels)
        return twin

    def _replay(
        self, per_unit: dict[str, list[Transitions]], progress: Progress | None
    ) -> dict[str, list[float]]:
        """Action replay of every demonstration into both units; each unit's curve."""
        curves: dict[str, list[float]] = {}
        # progress: the longitudinal unit costs most (2 actions, 7 states): 85 %
        share = {"longitudinal": (0.0, 0.85), "lateral": (0.85, 0.15)}
        for name, trs in per_unit.items():
            lo, width = share[name]

            def report(
                f: float, msg: str, lo: float = lo, width: float = width, name: str = name
            ) -> None:
                if progress is not None:
                    progress(lo + width * f, f"{name}: {msg}")

            curves[name] = action_replay(
                self.units[name], trs, self.params.replay_sweeps, self.params.replay_tol, report
            )
        return curves

    def _choose_params(
        self, per_unit: dict[str, list[Transitions]], progress: Progress | None
    ) -> None:
        """The automatic choice (``params.auto``): each unit's state weights by
        :func:`choose_weights`, then its h by :func:`choose_h` on a one-sweep
        replay; the units are rebuilt empty with the chosen values."""
        chosen: dict[str, UnitParams] = {}
        report: dict[str, Any] = {}
        for name, trs in per_unit.items():
            base: UnitParams = getattr(self.params, name)
            weights, w_scores = choose_weights(name, trs, base)
            unit_params = replace(base, state_weights=weights)
            probe = make_unit(name, unit_params, self.limits)
            action_replay(probe, trs, 1, 1.0)
            h, h_scores = choose_h(name, probe, unit_params, self.limits)
            chosen[name] = replace(unit_params, h=h)
            report[name] = {
                "weights_cv": w_scores,
                "h_cv_rmse": h_scores,
                "state_weights": list(weights),
                "h": h,
            }
            if progress is not None:
                progress(0.0, f"{name}: chose h = {h:g}")
        self.params = replace(
            self.params, longitudinal=chosen["longitudinal"], lateral=chosen["lateral"]
        )
        self.units = self._empty_units()
        self.info["auto"] = report

    def decide(self, state: FloatArray, error: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Best actions (Sec. 3.2) of both units: ((T_M, μ), (T_T,)), within the limits;
        the longitudinal unit's at :meth:`longitudinal_query`."""
        s_lon = self.longitudinal_query(longitudinal_state(state, error))
        a_lon, _ = self.longitudinal.best_action(s_lon)
        a_lat, _ = self.lateral.best_action(lateral_state(state, error))
        return a_lon, a_lat

    def _scaled_state(self, unit: str, s: FloatArray) -> FloatArray:
        """A state of ``unit`` in the scaled coordinates of d_s (Eq. 3.1)."""
        lwr = self.units[unit].lwr
        return np.asarray(s, float) * np.sqrt(lwr.feature_weights[: lwr.n_state])

    def state_distance(self, unit: str, s: FloatArray) -> float:
        """d_s (Eq. 3.1) from the state s of ``unit`` to the nearest stored state."""
        lwr = self.units[unit].lwr
        zs = self._scaled_state(unit, s)
        slot = lwr.state_neighbours(zs[None, :], 1)[0]
        return float(np.linalg.norm(lwr.scaled_at(slot)[0, : lwr.n_state] - zs))

    def longitudinal_query(self, s: FloatArray) -> FloatArray:
        """The longitudinal state the unit is asked for its action ("surge first").

        s itself, unless s lies farther than ``axis_distance`` (d_s, Eq. 3.1)
        from every stored state while a surge manoeuvre is under way: then the
        surge state s_x, s with the heave w and Δz set to rest, if s_x lies
        farther than ``axis_distance`` from rest (there is surge left to finish)
        and nearer a stored state than s. The bundled waypoint demonstrations each
        move along one axis from rest, so a state with surge and a height change
        pending is in none of them; entering mission-3d's descent still moving,
        the nearest stored states are the height demonstrations' starts, at
        rest: their descent, ducts down, lets the surge coast on for metres
        (README, "measured"). s_x finds the forward demonstration's braking, and
        the descent follows once the surge has stopped: the pilot's "x before
        height" (``sim.pilot``), from the data."""
        far = self.params.axis_distance
        if far <= 0 or len(self.longitudinal) == 0:
            return s
        surge = np.array(s, dtype=np.float64)
        surge[list(_HEAVE)] = 0.0
        scaled = self._scaled_state("longitudinal", np.stack([s, surge]))
        d_full, d_surge = self.longitudinal.lwr.state_distances(scaled)  # one compiled call
        if d_full <= far or float(np.linalg.norm(scaled[1])) <= far:
            return s
        return surge if d_surge < d_full else s

    def controller(
        self, learn: bool = True, exploration: Exploration | None = None, sim_params: Any = None
    ) -> AirshipController:
        """A controller flying with this learner (learning as it flies if ``learn``;
        with a held exploratory offset if ``exploration``)."""
        return AirshipController(self, learn, exploration, sim_params)

    # ---- persistence -----------------------------------------------------------------------

    def save(self, folder: str | Path) -> None:
        """Write ``learner.json`` (parameters, info) and one LWRQ file per unit into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        for name, unit in self.units.items():
            unit.save(folder / f"{name}.npz")
        meta = {
            "format": FORMAT,
            "version": FORMAT_VERSION,
            "params": self.params.as_dict(),
            "limits": self.limits,
            "info": self.info,
        }
        (folder / "learner.json").write_text(json.dumps(meta, indent=1))

    @classmethod
    def load(cls, folder: str | Path) -> AirshipLearner:
        """Read a learner written by :meth:`save`; ValueError naming what is wrong. A
        file without ``axis_distance`` (written before it) gets 0, its old decisions."""
        folder = Path(folder)
        try:
            meta = json.loads((folder / "learner.json").read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"{folder}: not an airship learner ({exc})") from None
        if meta.get("format") != FORMAT:
            raise ValueError(f"{folder}: not an airship learner (format {meta.get('format')!r})")
        version = meta.get("version")
        if version not in READABLE_VERSIONS:
            raise ValueError(
                f"{folder}: learner version {version}, expected one of {READABLE_VERSIONS}"
            )
        # a file written before ``axis_distance`` existed flies as it did: never surge first
        params = {"axis_distance": 0.0, **meta["params"]}
        learner = cls(AirshipLearnerParams.from_dict(params), info=meta.get("info"))
        learner.limits = {k: (float(v[0]), float(v[1])) for k, v in meta["limits"].items()}
        learner.units = {
            name: load_unit(
                folder / f"{name}.npz", name, getattr(learner.params, name), learner.limits, version
            )
            for name in UNITS
        }
        return learner
