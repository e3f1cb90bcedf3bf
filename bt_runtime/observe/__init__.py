"""What a run leaves and shows: the flight recorder, MCAP recordings, replay, status snapshots, the terminal monitor and tree drawings."""
