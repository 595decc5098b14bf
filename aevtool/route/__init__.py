"""Route pipeline: OpenStreetMap geometry (Overpass) + elevation (SRTM) -> a grade profile."""
