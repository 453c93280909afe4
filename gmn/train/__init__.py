"""Training: the LightningModule, callbacks and LightningCLI entry point."""
