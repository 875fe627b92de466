"""The simulated robots: MuJoCo models and environments, the Gymnasium wrapper, one recorded walk and its measures."""
