"""After planning: time parameterisation, trajectory export and MuJoCo playback."""
