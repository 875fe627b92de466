"""A real robot: ``scpg live`` drives the sCPG from a serial FSR and streams joint targets."""
