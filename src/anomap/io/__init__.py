"""Reading and writing: recordings, point clouds, trajectories. The only room that touches files."""
