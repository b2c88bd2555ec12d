"""The live flight: the real-time loop, its inputs, the 3D scene and its frames, live
autonomy and the replay of recordings in the view."""
