"""The model's rules (model/stream, rules, motion, metrics), compiled from their own source."""

from __future__ import annotations

from ..model import metrics, motion, rules, stream
from .jit import compile_rules

_stream = compile_rules(stream)
u01, free_point, duration = _stream.u01, _stream.free_point, _stream.duration

_rules = compile_rules(rules)
attraction, repulsion, weight = _rules.attraction, _rules.repulsion, _rules.weight
local_score, memory_update, eq1, argmax_cell = _rules.local_score, _rules.memory_update, _rules.eq1, _rules.argmax_cell
goal_pull, eq2_term, within_good_range, tracking_drive = (_rules.goal_pull, _rules.eq2_term,
                                                          _rules.within_good_range, _rules.tracking_drive)
memory_reading, grid_found, message_arrives = _rules.memory_reading, _rules.grid_found, _rules.message_arrives

_motion = compile_rules(motion, stages=("move_targets",))
place_robots, place_targets, move_targets = _motion.place_robots, _motion.place_targets, _motion.move_targets
boundary_force, step_robot, walk = _motion.boundary_force, _motion.step_robot, _motion.walk

_metrics = compile_rules(metrics, stages=("switch_modes",))
note_sensed, switch_modes, finish = _metrics.note_sensed, _metrics.switch_modes, _metrics.finish
entered, chose_goal, search_step = _metrics.entered, _metrics.chose_goal, _metrics.search_step
