"""How the balancebot graph is started: launcher library, graph definition, batch path."""
