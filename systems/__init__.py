"""Drake LeafSystems wrapping the coorgrasp_drake core (one system per module)."""
