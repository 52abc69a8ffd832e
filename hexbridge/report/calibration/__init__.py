"""The k_t calibration: sigmoid fits of a calibration study and their page
(:mod:`.report`)."""
