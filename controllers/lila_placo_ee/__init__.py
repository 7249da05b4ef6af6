"""The paper's end-effector baseline: mode-switching 2-axis control of the end-effector velocity, by placo IK."""
