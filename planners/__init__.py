"""hertzfix.planners: where to put the contacts on a part, and how hard to preload them."""
