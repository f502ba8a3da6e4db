"""Physics simulation behind one seam (interface.SimTask): our MuJoCo tasks (scene, mujoco_task,
tasks/), the robosuite adapters, and plan rollouts; registry.make_task builds a task by name."""
