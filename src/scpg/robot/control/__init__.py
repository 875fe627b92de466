"""The controller: spikes -> leg phases and joint targets (gait mapping, motor filter, commands, pacing); no MuJoCo."""
