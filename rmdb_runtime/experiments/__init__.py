"""Scenarios, the mock-hardware demo, chapter-6 reports and plots."""
