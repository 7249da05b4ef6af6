# Drive the cross robot from the terminal; the 'up' goal is scored.
robot: {type: cross2d, scene: cross, control_hz: 20}
input: {type: keyboard}
controller: {type: direct, gain: 0.5}
safety: {input_timeout_s: 0.2}
session: {task: up}
