declare module "plotly.js-cartesian-dist-min" {
  // plotly.js' cartesian bundle (scatter, bar, heatmap, box, …: every trace type the dashboard and
  // the service's figures use) — a third of the full bundle's size and start-up cost
  // the subset of plotly.js the dashboard calls
  const Plotly: {
    react(el: HTMLElement, data: object[], layout: object, config?: object): Promise<unknown>;
    restyle(el: HTMLElement, update: object, traces?: number[]): Promise<unknown>;
    animate(el: HTMLElement, frame: { data: object[]; traces: number[] }, opts: object): Promise<unknown>;
    purge(el: HTMLElement): void;
  };
  export default Plotly;
}
