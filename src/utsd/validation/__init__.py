"""Validation sets, the student policy encoding Enc(π) and the teacher reward."""

from utsd.validation.encoding import encode, is_competent, teacher_reward

__all__ = ["encode", "is_competent", "teacher_reward"]
