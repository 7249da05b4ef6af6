# The embedded default session of `lila-run` with no arguments: the 2-D cross robot driven by a recorded
# trace toward the "right" goal. It becomes the Panda breakfast scene with a simulated user once those land.
robot: {type: cross2d, scene: cross, headless: true, control_hz: 20}
input: {type: replay}
controller: {type: direct}
session: {task: right, duration_s: 4.0}
