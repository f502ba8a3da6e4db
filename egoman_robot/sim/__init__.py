"""Physics simulation behind one seam (interface.SimTask and its optional capability Protocols):
our MuJoCo tasks (scene, mujoco_task, tasks/), the robosuite adapters, rendering; intents maps an
intent text to a task; registry.make_task builds a task by name. Plans are executed in a task by
compose.execution."""
