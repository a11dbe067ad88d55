/** The one error every decoder throws on bad input; `field` names what is wrong (SPEC.md "Errors"). */
export class FormatError extends Error {
  override readonly name = 'FormatError';
  constructor(
    readonly format: string,
    readonly field: string,
    readonly reason: string,
  ) {
    super(`${format}: ${field}: ${reason}`);
  }
}
