"""Drawing one museum at one moment (Matplotlib): the arena, robots, targets and the team memory.
Below the report and the environment, which both draw with it (the GIF's frames, `render()`);
it knows only the config and the model's codes."""
