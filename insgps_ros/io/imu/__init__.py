"""IMU sample files: the CSV layouts of DESIGN.md (engineering units or raw DAQ volts)."""
