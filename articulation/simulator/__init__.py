"""The paper's planar articulated-bus model, its damping control, manoeuvres, sensors and faults."""
