"""Exploration and motion on the map: frontiers, cost-weighted grid paths, smoothing, following."""
