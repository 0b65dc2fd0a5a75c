"""The scene: cameras, arena, placement, the robosuite environment, rendering."""
