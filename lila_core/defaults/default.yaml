# The embedded default session of `lila-run` with no arguments: the Panda at the breakfast buffet (the robot's
# preset brings the scene and the bundled LILA model), a simulated person who types an instruction and does the
# task with a 2-axis input, in real time, until the task is complete or a minute has passed. The table is laid
# out the same way every run (seed 0; --seed N for another layout).
robot: {type: panda-bullet, headless: true}
input: {type: sim-user, request: put the banana in the basket}
session: {duration_s: 60, stop_on_complete: true, seed: 0}
