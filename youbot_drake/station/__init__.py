"""The simulated world: the scenario file, the house, the youBot's plant and driver, its
sensors, and the simulator. The robot's program (`youbot_drake.autonomy`) never imports it."""
