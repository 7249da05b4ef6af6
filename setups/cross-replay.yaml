# The cross robot driven by a recorded trace (paths are relative to this file).
robot: {type: cross2d, scene: cross, headless: true, control_hz: 20}
input: {type: replay, path: traces/cross-up.jsonl}
controller: {type: direct}
session: {task: up, duration_s: 4.0}
