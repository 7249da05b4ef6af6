# The 2-D cross robot driven by a recorded trace toward the "right" goal (paths are relative to this file).
robot: {type: cross2d, scene: cross, headless: true, control_hz: 20}
input: {type: replay, path: traces/cross-right.jsonl}
controller: {type: direct}
session: {task: right, duration_s: 4.0}
