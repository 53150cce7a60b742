"""Every matplotlib figure surfopt draws."""
