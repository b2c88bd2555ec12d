"""The case studies of Daskiran (2016) Ch. 3.5 and Ch. 4 on the UGV model.

Each case is a function ``(quick: bool, seed: int) -> CaseResult`` (numbers,
notes, figure data); ``airship-studio reproduce`` runs them and draws the
figures. The GNC expert of Fig. 4.2 and the waypoint runs are in
:mod:`learner.case_studies.gnc`.
"""

from learner.case_studies.ch3_continuous import ch3_continuous_action
from learner.case_studies.ch3_tabular import ch3_continuous_state, ch3_discrete
from learner.case_studies.ch4 import ch4_multi_action, ch4_single_action
from learner.case_studies.gnc import GNCExpert, WaypointRun, drive
from learner.case_studies.result import CaseResult, Figure, LinePanel, MapPanel, Series

__all__ = [
    "CaseResult",
    "Figure",
    "GNCExpert",
    "LinePanel",
    "MapPanel",
    "Series",
    "WaypointRun",
    "ch3_continuous_action",
    "ch3_continuous_state",
    "ch3_discrete",
    "ch4_multi_action",
    "ch4_single_action",
    "drive",
]
