"""Episode rules (API, loader, selection, time budget), keywords: what the robot says and does in reply."""
