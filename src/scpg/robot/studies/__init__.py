"""Robot studies: closed against open loop under a condition, the load response, the gait targets."""
