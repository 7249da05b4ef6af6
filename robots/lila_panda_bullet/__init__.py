"""The Franka Panda in PyBullet, the breakfast-buffet scene, and its scripted expert."""
