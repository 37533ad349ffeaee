"""The onboard landing stack: its config, the cycle that runs its parts, and the composition root that builds it."""

from specfuse.stack.compose import build_stack
from specfuse.stack.config import StackConfig, load_stack_config
from specfuse.stack.onboard import CycleOutput, OnboardStack, StackReport

__all__ = ["CycleOutput", "OnboardStack", "StackConfig", "StackReport", "build_stack", "load_stack_config"]
