export function Progress({ label, fraction, testId }: { label: string; fraction: number; testId: string }) {
  return (
    <div className="progress" data-testid={testId}>
      <span>{label}</span>
      <progress max={1} value={fraction} aria-label={label} />
      <span className="num">{Math.round(fraction * 100)} %</span>
    </div>
  );
}
