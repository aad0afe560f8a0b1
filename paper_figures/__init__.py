"""Paper figures redrawn from results/ only."""
