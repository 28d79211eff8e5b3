"""The sea: JONSWAP waves, their Airy currents, steady currents and sea-state presets."""
