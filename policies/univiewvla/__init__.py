"""The UniviewVLA policy family's model core (torch).

Modules, one concept each: ``vq`` (image VQ-VAE), ``fast`` (FAST action tokenizer),
``prompts`` and ``vocab`` (one token space), ``transformer`` (causal transformer with a
KV cache), ``compression`` (MITC), ``selection`` (action-entropy view selection),
``sequence`` (stage layouts and generation grammar), ``model`` (``UniviewVLA``) and
``checkpoint`` (safetensors + JSON).
"""
