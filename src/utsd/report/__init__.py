"""Reports: aggregate run directories into tables, rliable statistics and figures."""
