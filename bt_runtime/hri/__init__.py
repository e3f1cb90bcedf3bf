"""The human-in-the-loop channel: requests to a person and their answers, in-process or on the bus."""
