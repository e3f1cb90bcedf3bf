"""`bt-runtime teach SKILL`: a person teaches a skill from the browser (docs/teach.md).

`session`: what the page commands: the simulated arm jogged along jerk-limited moves (`SimTeach`) or the
real arm in free drive (`FreeDriveTeach`), each recording demonstrations into the demos' CSV format;
`view`: the cell drawn from the page's orbiting camera; `server`: the page and its HTTP routes; `correct`:
the page beside a run (`run --corrections`), a running skill taken over and its correction kept; `cli`:
the commands.
"""
