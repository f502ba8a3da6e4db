"""Our MuJoCo tasks, one per file, each a MujocoTask subclass modelled on an EgoMAN intent."""
