"""Stage 2, the model: the paper's rules written once in plain Python (`rules`, ...), the config
packed as arrays (`params`) and the plain-Python reference episode (`reference`), the test oracle."""
