"""Force plates: plate types, zeroing, the lab-frame wrench, central axis, masks and body mass."""
