# The cross robot driven by a recorded trace (path relative to where lila-run is started).
robot: {type: cross2d, scene: cross, headless: true, control_hz: 20}
input: {type: replay, path: setups/traces/cross-up.jsonl}
controller: {type: direct}
session: {task: up, duration_s: 4.0}
